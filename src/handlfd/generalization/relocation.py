"""Relocation: where each segment of a demonstration must end after objects moved (eq. 3.7).

Every step's end pose is defined in a frame: the object it acts on (pick up,
push, locate: the grasp or contact follows the object), the object below
(stack), the reference frame (place: the target stays), or, for a rise, the
frame of the step before it (a rise goes up from where that step ended). With F the frame
before and F' after the relocation, the new end pose is F' F^-1 T_end
(thesis eq. 3.7, r_T_h' = r_T_o' o_T_h); it becomes the goal of that
segment's DMP and the start of the next one.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from handlfd.geometry import invert_transform, transform_from_pq
from handlfd.skills.params import Stack
from handlfd.skills.program import Program

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class GoalError:
    """How far a segment's generated motion ends from its relocated goal [m] (eq. 3.7)."""

    skill: str
    object: int | None
    goal_error_m: float

    def to_json(self) -> dict[str, Any]:
        return {"skill": self.skill, "object": self.object, "goal_error_m": self.goal_error_m}

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> GoalError:
        return cls(data["skill"], data["object"], data["goal_error_m"])


@dataclass(frozen=True)
class SegmentGoal:
    """A segment's DMP sent to its relocated goal: the goal pose (4, 4), the generated
    ``(t, p, q)`` and how far its end misses the goal."""

    dmp: Any
    goal: FloatArray
    generated: tuple[FloatArray, FloatArray, FloatArray]
    goal_error_m: float

    @property
    def error(self) -> GoalError:
        return GoalError(self.dmp.skill, self.dmp.object, self.goal_error_m)


def step_frames(program: Program) -> list[FloatArray]:
    """The frame (4, 4) each step's end pose is defined in, in program order."""
    frames: list[FloatArray] = []
    for s, poses in zip(program.steps, program.pose_history(), strict=False):  # poses before s
        if s.skill in ("pick_up", "push", "locate") and s.object is not None:
            frames.append(poses[s.object].copy())
        elif isinstance(s.params, Stack):
            frames.append(poses[s.params.onto].copy())
        elif s.skill in ("move_to", "move_with") and frames:
            # A rise goes up from where the step before it ended: it follows that step's frame
            # (the cube just grasped, the cube a stack stands on; a place's reference frame).
            frames.append(frames[-1].copy())
        else:
            frames.append(np.eye(4))
    return frames


def adapt_with_dmps(
    demo: Any, labels: Any, original: Program, adapted: Program, dmps: Any = None
) -> list[SegmentGoal]:
    """Each segment's DMP generated from the adapted start to the adapted goal.

    ``dmps``: the segments' DMPs when learned already (what ``attach_motions`` returns);
    learned from ``demo`` and ``labels`` otherwise.

    Returns per segment its DMP, the goal pose, the generated (t, p, q), and the DMP's goal
    error [m] (where its motion ends vs the relocated goal).
    """
    from handlfd.generalization.dmp import learn_segment_dmps

    if dmps is None:
        dmps = learn_segment_dmps(demo, labels)
    before, after = step_frames(original), step_frames(adapted)
    out: list[SegmentGoal] = []
    start = None
    for seg_dmp, F0, F1 in zip(dmps, before, after, strict=True):
        T_end = transform_from_pq(seg_dmp.p[-1], seg_dmp.q[-1])
        goal = F1 @ invert_transform(F0) @ T_end
        t, p, q = seg_dmp.generate(start=start, goal=goal)
        error = float(np.linalg.norm(p[-1] - goal[:3, 3]))
        out.append(SegmentGoal(seg_dmp, goal, (t, p, q), error))
        start = goal
    return out


#: The table top the objects may be moved on (the simulated table) [m], x and y ranges.
TABLE_X = (-0.55, 0.8)
TABLE_Y = (-0.5, 0.5)
#: Objects closer than this (centre to centre) would overlap [m] (6 cm cubes + margin).
MIN_OBJECT_DISTANCE_M = 0.075
#: Two cubes the task puts, or pushes past, at one level closer than this [m] would collide.
TASK_CLEARANCE_M = 0.08


def _segment_distance(a: FloatArray, b: FloatArray, c: FloatArray) -> float:
    """Distance from point ``c`` to the segment ``a``-``b`` (2D)."""
    ab = b - a
    s = 0.0 if not ab.any() else float(np.clip(np.dot(c - a, ab) / np.dot(ab, ab), 0.0, 1.0))
    return float(np.linalg.norm(a + s * ab - c))


def move_value_problems(moves: dict[int, tuple[float, float, float]]) -> list[str]:
    """Moves that are not finite numbers (checked before anything is taught or run)."""
    return [
        f"the move of object {marker} must be numbers (DX and DY in metres, DYAW in degrees), "
        f"not {', '.join(f'{float(v):g}' for v in move)}; give finite values."
        for marker, move in moves.items()
        if not np.all(np.isfinite(np.asarray(move, dtype=np.float64)))
    ]


def relocation_problems(
    program: Program, moves: dict[int, tuple[float, float, float]]
) -> list[str]:
    """Why the objects may not be moved so before the task starts (empty list: they may).

    ``moves``: marker -> (dx, dy [m], dyaw [deg]). Each moved object must land on the
    table, not on another object, and the adapted task must not put or push one cube
    where another stands at the same level (within :data:`TASK_CLEARANCE_M`), nor leave
    another cube where the fingers come down behind one to push it (:data:`PUSH_APPROACH_M`;
    unless the demonstrated task had it so). Every
    problem is one sentence naming the objects and, for the task, the step. The command
    line and the web application refuse the same moves with the same words.
    """
    from handlfd.skills.program import ProgramError

    problems = move_value_problems(moves)
    if problems:
        return problems
    try:
        moved = program.relocated(moves)
    except ProgramError as exc:
        return [str(exc)]
    for marker in moves:
        x, y = (float(v) for v in moved.objects[marker][:2, 3])
        if not (TABLE_X[0] <= x <= TABLE_X[1] and TABLE_Y[0] <= y <= TABLE_Y[1]):
            problems.append(
                f"object {marker} would be at ({x:.2f}, {y:.2f}) m, off the table; x must be "
                f"within {TABLE_X[0]}...{TABLE_X[1]} m and y within {TABLE_Y[0]}...{TABLE_Y[1]} m."
            )
            continue
        for other, T in sorted(moved.objects.items()):
            d = float(np.hypot(x - T[0, 3], y - T[1, 3]))
            if other != marker and d < MIN_OBJECT_DISTANCE_M:
                problems.append(
                    f"object {marker} would overlap object {other} ({100 * d:.1f} cm apart, at "
                    f"least {100 * MIN_OBJECT_DISTANCE_M:.1f} cm needed); choose another spot."
                )
    if problems:
        return problems
    states = moved.states()
    for n, (step, before, after) in enumerate(
        zip(moved.steps, states, states[1:], strict=False), 1
    ):
        if step.skill not in ("place", "stack", "push"):
            continue
        verb = "push" if step.skill == "push" else "put"
        for k, T in sorted(after.poses.items()):  # what the step moves (a stack goes along)
            if np.allclose(T, before.poses[k]) and k != step.object:
                continue
            a = before.poses[k][:2, 3] if step.skill == "push" else T[:2, 3]
            for j, U in sorted(after.poses.items()):
                if j == k or abs(U[2, 3] - T[2, 3]) >= 0.03:
                    continue
                d = _segment_distance(a, T[:2, 3], U[:2, 3])
                if d < TASK_CLEARANCE_M:
                    problems.append(
                        f"step {n} ({step.skill}) would {verb} object {k} within "
                        f"{100 * d:.1f} cm of object {j} (at least {100 * TASK_CLEARANCE_M:.0f} "
                        "cm needed); move the objects apart or edit the task."
                    )
    problems += _push_approach_problems(program, moved)
    return problems


#: Where the fingers come down behind a pushed cube [m from its centre, against the push],
#: and how far from there another cube at its level must stand (its half diagonal + the
#: closed fingers' half diagonal + 2 mm).
PUSH_APPROACH_M = 0.06
PUSH_APPROACH_CLEAR_M = (0.03 + 0.012) * np.sqrt(2) + 0.002


def _push_approaches(program: Program) -> list[tuple[int, int, int, float]]:
    """(step number, pushed object, nearest other object at its level, distance [m] from
    where the fingers come down behind the pushed cube to that object's centre)."""
    states = program.states()
    out = []
    for n, (step, before, after) in enumerate(
        zip(program.steps, states, states[1:], strict=False), 1
    ):
        k = step.object
        if step.skill != "push" or k is None:
            continue
        a, b = before.poses[k][:2, 3], after.poses[k][:2, 3]
        if np.linalg.norm(b - a) < 1e-6:
            continue
        back = a - PUSH_APPROACH_M * (b - a) / np.linalg.norm(b - a)
        level = before.poses[k][2, 3]
        near = [
            (float(np.linalg.norm(U[:2, 3] - back)), j)
            for j, U in before.poses.items()
            if j != k and abs(U[2, 3] - level) < 0.03
        ]
        if near:
            d, j = min(near)
            out.append((n, k, j, d))
    return out


def _push_approach_problems(program: Program, moved: Program) -> list[str]:
    """Pushes of the moved task whose fingers would come down onto another cube behind the
    pushed one, where the demonstrated task had room (a move must not take it away)."""
    had = {n: d for n, _, _, d in _push_approaches(program)}
    return [
        f"step {n} (push) would bring the fingers down behind object {k} onto object {j} "
        f"({100 * d:.1f} cm from where they come down, at least "
        f"{100 * PUSH_APPROACH_CLEAR_M:.1f} cm needed); move the objects apart or edit the task."
        for n, k, j, d in _push_approaches(moved)
        if d < PUSH_APPROACH_CLEAR_M and d < had.get(n, np.inf)
    ]
