"""TP-GMM (several demonstrations) vs one demonstration's DMP on held-out object placements.

The approach of ``pick_up`` (from where the hand starts to the grasp): 8 synthesized
demonstrations (realistic noise, 30 Hz, random cube placements, true segments) train a
TP-GMM with two task frames, the segment's start pose and the target cube; the DMP is learned
from the first of them and sent to the new grasp by eq. 3.7. Both are compared on 12 held-out
demonstrations with the new start and cube: end-point error against where the demonstrator
grasped, and path shape error (RMS over normalised time) against the demonstrated path.

    python benchmarks/bench_tpgmm.py [--train 8] [--test 12]
"""

from __future__ import annotations

import argparse

import numpy as np

from handlfd.generalization.dmp import SegmentDMP, learn_dmp
from handlfd.generalization.tpgmm import TPGMM, Frame
from handlfd.geometry import invert_transform, matrix_from_quat, rot_z, transform_from_pq
from handlfd.processing import process
from handlfd.synth import synthesize


def approach(seed: int):  # type: ignore[no-untyped-def]
    """(t, p, q, T_start, T_obj) of the first pick_up of a synthesized demonstration."""
    syn = synthesize("pick_up@3,place", seed=seed, noise="realistic", hand_rate_hz=30.0)
    demo = process(syn.recording).demonstration
    seg = next(s for s in syn.labels if s.skill == "pick_up")
    a, b = np.searchsorted(demo.t, [seg.start, seg.end])
    b = min(int(b), demo.t.size - 1)
    t, p, q = demo.t[a : b + 1] - demo.t[a], demo.p_ref_tcp[a : b + 1], demo.q_ref_tcp[a : b + 1]
    k = list(demo.object_ids).index(3)
    R = matrix_from_quat(demo.q_ref_obj[b, k])
    up = int(np.argmax(np.abs(R[2])))
    heading = R[:, (up + 1) % 3]
    T_obj = np.eye(4)
    T_obj[:3, :3] = rot_z(float(np.arctan2(heading[1], heading[0])))
    T_obj[:3, 3] = demo.p_ref_obj[b, k]
    return t, p, q, transform_from_pq(p[0], q[0]), T_obj


def frames_of(T_start: np.ndarray, T_obj: np.ndarray) -> list[Frame]:
    return [Frame(T_start[:3, :3], T_start[:3, 3]), Frame(T_obj[:3, :3], T_obj[:3, 3])]


def shape_error(p: np.ndarray, ref: np.ndarray) -> float:
    s = np.linspace(0, 1, 100)
    a = np.stack([np.interp(s, np.linspace(0, 1, len(p)), p[:, i]) for i in range(3)], 1)
    b = np.stack([np.interp(s, np.linspace(0, 1, len(ref)), ref[:, i]) for i in range(3)], 1)
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--train", type=int, default=8)
    parser.add_argument("--test", type=int, default=12)
    args = parser.parse_args()
    train = [approach(13000 + i) for i in range(args.train)]
    test = [approach(14000 + i) for i in range(args.test)]
    # The number of components from the training demonstrations only: the one that
    # reproduces them best (end point + path shape); EM with many components on a few
    # demonstrations of varying pace can settle on poor optima.
    fits = []
    for k in range(2, 9):
        model = TPGMM.fit(
            [(t, p) for t, p, _, _, _ in train],
            [frames_of(Ts, To) for _, _, _, Ts, To in train],
            n_components=k,
        )
        err = np.mean(
            [
                np.linalg.norm(g[-1] - p[-1]) + shape_error(g, p)
                for _, p, _, Ts, To in train
                for g in [model.reproduce(frames_of(Ts, To), n_samples=200)[1]]
            ]
        )
        fits.append((float(err), k, model))
    _, n_components, model = min(fits, key=lambda f: f[0])
    print(f"TP-GMM components chosen on the training demonstrations: {n_components}\n")
    t0, p0, q0, _, To0 = train[0]
    dmp = SegmentDMP("pick_up", 3, t0, p0, q0, learn_dmp(t0, p0, q0))
    T_end0 = transform_from_pq(p0[-1], q0[-1])
    rows = {"DMP (1 demo)": [], f"TP-GMM ({args.train} demos)": []}
    for _, p, _, Ts, To in test:
        goal = To @ invert_transform(To0) @ T_end0
        _, pd, _ = dmp.generate(start=Ts, goal=goal)
        _, pg = model.reproduce(frames_of(Ts, To), n_samples=200)
        for name, gen in zip(rows, (pd, pg), strict=True):
            rows[name].append((np.linalg.norm(gen[-1] - p[-1]), shape_error(gen, p)))
    print("| method | end-point error median / max [mm] | path shape RMS median / max [mm] |")
    print("|---|---|---|")
    for name, r in rows.items():
        e = 1000 * np.array(r)
        print(
            f"| {name} | {np.median(e[:, 0]):.1f} / {e[:, 0].max():.1f} | "
            f"{np.median(e[:, 1]):.1f} / {e[:, 1].max():.1f} |"
        )


if __name__ == "__main__":
    main()
