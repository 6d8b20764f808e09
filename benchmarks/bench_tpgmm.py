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

from handlfd.generalization.dmp import SegmentDMP, learn_dmp, segment_span
from handlfd.generalization.tpgmm import fit_best, path_rms, segment_data
from handlfd.geometry import invert_transform, transform_from_pq
from handlfd.processing import process
from handlfd.synth import synthesize


def approach(seed: int):  # type: ignore[no-untyped-def]
    """(t, p, q, frames) of the first pick_up of a synthesized demonstration."""
    syn = synthesize("pick_up@3,place", seed=seed, noise="realistic", hand_rate_hz=30.0)
    demo = process(syn.recording).demonstration
    seg = next(s for s in syn.labels if s.skill == "pick_up")
    t, p, frames = segment_data(demo, seg)
    a, b = segment_span(demo.t, seg)
    return t, p, demo.q_ref_tcp[a : b + 1], frames


def pose(frame) -> np.ndarray:  # type: ignore[no-untyped-def]
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = frame.A, frame.b
    return T


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--train", type=int, default=8)
    parser.add_argument("--test", type=int, default=12)
    args = parser.parse_args()
    train = [approach(13000 + i) for i in range(args.train)]
    test = [approach(14000 + i) for i in range(args.test)]
    # The number of components from the training demonstrations only (fit_best).
    model, _ = fit_best(
        [(t, p) for t, p, _, _ in train], [f for *_, f in train], components=range(2, 9)
    )
    print(f"TP-GMM components chosen on the training demonstrations: {model.priors.size}\n")
    t0, p0, q0, frames0 = train[0]
    dmp = SegmentDMP("pick_up", 3, t0, p0, q0, learn_dmp(t0, p0, q0))
    T_end0 = transform_from_pq(p0[-1], q0[-1])
    rows: dict[str, list[tuple[float, float]]] = {
        "DMP (1 demo)": [],
        f"TP-GMM ({args.train} demos)": [],
    }
    for _, p, _, frames in test:
        goal = pose(frames[1]) @ invert_transform(pose(frames0[1])) @ T_end0
        _, pd, _ = dmp.generate(start=pose(frames[0]), goal=goal)
        _, pg = model.reproduce(frames, n_samples=200)
        for name, gen in zip(rows, (pd, pg), strict=True):
            rows[name].append((float(np.linalg.norm(gen[-1] - p[-1])), path_rms(gen, p)))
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
