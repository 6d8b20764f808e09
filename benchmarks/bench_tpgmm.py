"""TP-GMM (several demonstrations) vs one demonstration's DMP on held-out object placements.

The approach of ``pick_up`` (from where the hand starts to the grasp): 8 synthesized
demonstrations (realistic noise, 30 Hz, random cube placements, true segments) train a
TP-GMM with two task frames, the segment's start pose and the target cube; the DMP is learned
from the first of them and sent to the new grasp by eq. 3.7. Both are compared on 12 held-out
demonstrations with the new start and cube: end-point error against where the demonstrator
grasped, and path shape error (RMS over normalised time) against the demonstrated path.

Simulated success: the whole task (pick up cube 3, place it) learned as a TP-GMM per step
from the same 8 demonstrations, and as one demonstration's program with its DMPs; each
held-out demonstration's object placements become a relocation of that program (the place
target stays in the reference frame), executed on the simulated arm with the TP-GMM's and
with the DMPs' motions (same plan otherwise, same 2 cm clearance).

    python benchmarks/bench_tpgmm.py [--train 8] [--test 20]
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import argparse

import numpy as np

from handlfd.errors import HandlfdError
from handlfd.generalization.dmp import SegmentDMP, learn_dmp, segment_span
from handlfd.generalization.tpgmm import fit_best, path_rms, segment_data
from handlfd.geometry import invert_transform, transform_from_pq
from handlfd.synth import synthesize
from handlfd.workflow import process


def demonstration(seed: int):  # type: ignore[no-untyped-def]
    syn = synthesize("pick_up@3,place", seed=seed, noise="realistic", hand_rate_hz=30.0)
    return process(syn.recording).demonstration, syn.labels


def approach(demo, labels):  # type: ignore[no-untyped-def]
    """(t, p, q, frames) of the first pick_up of a demonstration."""
    seg = next(s for s in labels if s.skill == "pick_up")
    t, p, frames = segment_data(demo, seg)
    a, b = segment_span(demo.t, seg)
    return t, p, demo.q_ref_tcp[a : b + 1], frames


def simulated_success(train, test) -> tuple[dict[str, list[tuple[bool, float]]], dict[str, list]]:  # type: ignore[no-untyped-def]
    """Success and largest object error of the whole task at each held-out placement, and
    each step's travel record (which motion ran, its generated end error)."""
    from bench_relocation import valid_relocation
    from handlfd import workflow
    from handlfd.generalization.tpgmm import learn_task_model
    from handlfd.geometry import yaw_from_matrix

    task_model = learn_task_model([(f"train {i}", d, l) for i, (d, l) in enumerate(train)])
    reference, _ = workflow.program(*train[0])
    out: dict[str, list[tuple[bool, float]]] = {"DMP (1 demo)": [], "TP-GMM": []}
    travels: dict[str, list] = {name: [] for name in out}
    for demo, labels in test:
        placed = workflow.program(demo, labels, motions=False)[0].objects
        moves = {
            k: (
                float(placed[k][0, 3] - T[0, 3]),
                float(placed[k][1, 3] - T[1, 3]),
                float(np.degrees(yaw_from_matrix(placed[k][:3, :3]) - yaw_from_matrix(T[:3, :3]))),
            )
            for k, T in reference.objects.items()
            if k in placed
        }
        if not valid_relocation(reference, moves):
            print(f"  skipped by bench_relocation's validity filter: {moves}")
            continue
        for name, motion in (("DMP (1 demo)", "dmp"), ("TP-GMM", "tpgmm")):
            try:
                task = workflow.adapt(reference, moves, motion=motion, task_model=task_model)
                result = workflow.run(task)
                err = max(v["error_m"] for v in result.objects.values())
                out[name].append((result.success, err))
                travels[name] += [st for st in result.steps if st.motion is not None]
                if not result.success:
                    worst = max(result.objects, key=lambda k: result.objects[k]["error_m"])
                    print(f"  {name}: object {worst} off by {1000 * err:.0f} mm; moves {moves}")
            except HandlfdError as exc:
                print(f"  {name}: {exc}")
                out[name].append((False, float("nan")))
    return out, travels


def pose(frame) -> np.ndarray:  # type: ignore[no-untyped-def]
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = frame.A, frame.b
    return T


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--train", type=int, default=8)
    parser.add_argument("--test", type=int, default=20)
    args = parser.parse_args()
    train_demos = [demonstration(13000 + i) for i in range(args.train)]
    test_demos = [demonstration(14000 + i) for i in range(args.test)]
    train = [approach(*d) for d in train_demos]
    test = [approach(*d) for d in test_demos]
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
    print(
        "\n| motions | held-out placements | simulated success | median max object error [mm] "
        "| travels: as generated / bent onto goal / planner instead "
        "| generated end error median / max [mm] |"
    )
    print("|---|---|---|---|---|---|")
    success, travels = simulated_success(train_demos, test_demos)
    for name, r in success.items():
        ok = [x[0] for x in r]
        errs = np.array([x[1] for x in r], dtype=float)
        kinds = [st.motion for st in travels[name]]
        ends = 1000 * np.array(
            [st.generated_end_error_m for st in travels[name] if st.generated_end_error_m]
        )
        print(
            f"| {name} | {len(r)} | {100 * np.mean(ok):.0f} % | {1000 * np.nanmedian(errs):.1f} "
            f"| {sum(k != 'planner' and not k.endswith('(corrected)') for k in kinds)} / "
            f"{sum(k.endswith('(corrected)') for k in kinds)}"
            f" / {sum(k == 'planner' for k in kinds)} "
            f"| {np.median(ends):.1f} / {ends.max():.1f} |"
        )


if __name__ == "__main__":
    main()
