"""Relocated objects: the task program adapted to moved objects, executed on the simulated arm.

Random relocations (up to +-15 cm in x and y, +-45 deg yaw) of one object per
run, kept on the table, clear of the other objects and of where objects go,
across the four scenarios (synthesized, realistic noise, HMM segments).
Success as for ``simulate``: every object within 2 cm of where the adapted
program leaves it. Each relocation runs twice in the same run: with the planner's straight
motions and with the demonstrated motions as DMPs (``handlfd adapt``'s default); reported
beside success: the DMPs' goal errors (eq. 3.7 goals) and the least clearance the robot
kept from cubes a motion does not handle, measured on the physics.

    python benchmarks/bench_relocation.py [--runs 104] [--seed 9700]
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import argparse

import numpy as np

from handlfd import workflow
from handlfd.errors import HandlfdError
from handlfd.generalization.relocation import relocation_problems
from handlfd.simulation.events import Clearance, PhaseStart
from handlfd.synth import SCENARIOS, synthesize


def clear(program, marker: int, move: tuple[float, float, float]) -> bool:  # type: ignore[no-untyped-def]
    """The moved object stays in the demonstrations' workspace, 10 cm from every other
    object at the start, and the move is one the task allows (:func:`relocation_problems`)."""
    return valid_relocation(program, {marker: move})


def valid_relocation(program, moves: dict[int, tuple[float, float, float]]) -> bool:  # type: ignore[no-untyped-def]
    """:func:`clear` for several moved objects."""
    moved = program.relocated(moves)
    for marker in moves:
        xy = moved.objects[marker][:2, 3]
        if not (0.05 <= xy[0] <= 0.5 and -0.26 <= xy[1] <= 0.26):
            return False
        for k, T in moved.objects.items():
            if k != marker and np.linalg.norm(T[:2, 3] - xy) < 0.10:
                return False
    return not relocation_problems(program, moves)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=104)
    parser.add_argument(
        "--seed", type=int, default=9700, help="First synthesizer seed (the moves follow it)."
    )
    args = parser.parse_args()
    rng = np.random.default_rng(2027 + args.seed - 9700)
    results = []
    programs = []
    for si, scenario in enumerate(SCENARIOS):
        for i in range(3):
            syn = synthesize(
                scenario, seed=args.seed + 100 * si + i, hand_rate_hz=(8.0, 15.0, 30.0)[i]
            )
            programs.append((scenario, workflow.teach(syn.recording)))
    n = tries = 0
    while n < args.runs:
        scenario, taught = programs[n % len(programs)]
        program = taught.program
        marker = int(rng.choice(sorted(program.objects)))
        move = (
            float(rng.uniform(-0.15, 0.15)),
            float(rng.uniform(-0.15, 0.15)),
            float(rng.uniform(-45, 45)),
        )
        tries += 1
        if tries > 200 * args.runs:
            raise SystemExit("no valid relocations found: the filter rejects every move")
        if not clear(program, marker, move):
            continue
        goal_err = float("nan")
        for motion in ("planner", "dmp"):
            try:
                task = workflow.adapt(taught, {marker: move}, motion=motion)  # type: ignore[arg-type]
                goal_err = max(a.goal_error_m for a in task.dmp_goal_errors or [])
                result = workflow.run(task)
                ok, err = result.success, max(v["error_m"] for v in result.objects.values())
                least = min(
                    (e.least_m for e in result.events if isinstance(e, Clearance)),
                    default=np.inf,
                )
            except HandlfdError as exc:  # unreachable after the move
                ok, err, least = False, float("nan"), float("nan")
                print(
                    f"  {scenario} ({motion}), object {marker} moved by {move[0]:+.3f} m, "
                    f"{move[1]:+.3f} m, {move[2]:+.0f} deg: {exc}"
                )
            if not ok and err == err:
                worst = max(result.objects, key=lambda k: result.objects[k]["error_m"])
                print(
                    f"  failed ({motion}): {scenario}, object {marker} moved by "
                    f"{move[0]:+.3f} m, {move[1]:+.3f} m, {move[2]:+.0f} deg; "
                    f"object {worst} off by {1000 * err:.0f} mm"
                )
            if motion == "dmp" and err == err:
                travels = [
                    e.generated
                    for e in result.events
                    if isinstance(e, PhaseStart) and e.generated is not None
                ]
                planned = len(travels) - sum(travels)
                if planned:
                    print(f"  {scenario}: {planned} of {len(travels)} DMP travels out of reach")
            results.append((scenario, motion, ok, err, least, goal_err))
        n += 1
    print(
        "| scenario | motions | relocations | success | median max error [mm] "
        "| least clearance [mm] | runs >= 2 cm | max DMP goal error [mm] |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for sc in [*SCENARIOS, None]:
        for motion in ("planner", "dmp"):
            rows = [r for r in results if (sc is None or r[0] == sc) and r[1] == motion]
            errs = np.array([r[3] for r in rows], dtype=float)
            least = np.array([r[4] for r in rows], dtype=float)
            goal = "" if motion == "planner" else f"{1000 * max(r[5] for r in rows):.2f}"
            print(
                f"| {sc or 'all'} | {motion} | {len(rows)} | "
                f"{100 * np.mean([r[2] for r in rows]):.0f} % | "
                f"{1000 * np.nanmedian(errs):.1f} | {1000 * np.nanmin(least):.1f} | "
                f"{100 * np.mean(least >= 0.02):.0f} % | {goal} |"
            )


if __name__ == "__main__":
    main()
