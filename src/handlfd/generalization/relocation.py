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

from typing import Any

import numpy as np
from numpy.typing import NDArray

from handlfd.geometry import invert_transform, transform_from_pq
from handlfd.skills.program import Program

FloatArray = NDArray[np.float64]


def step_frames(program: Program) -> list[FloatArray]:
    """The frame (4, 4) each step's end pose is defined in, in program order."""
    frames: list[FloatArray] = []
    for s, poses in zip(program.steps, program.pose_history(), strict=False):  # poses before s
        if s.skill in ("pick_up", "push", "locate") and s.object is not None:
            frames.append(poses[s.object].copy())
        elif s.skill == "stack":
            frames.append(poses[int(s.params["onto"])].copy())
        elif s.skill in ("move_to", "move_with") and frames:
            # A rise goes up from where the step before it ended: it follows that step's frame
            # (the cube just grasped, the cube a stack stands on; a place's reference frame).
            frames.append(frames[-1].copy())
        else:
            frames.append(np.eye(4))
    return frames


def adapt_with_dmps(
    demo: Any, labels: Any, original: Program, adapted: Program, dmps: Any = None
) -> list[dict[str, Any]]:
    """Each segment's DMP generated from the adapted start to the adapted goal.

    ``dmps``: the segments' DMPs when learned already (what ``attach_motions`` returns);
    learned from ``demo`` and ``labels`` otherwise.

    Returns per segment: skill, object, the goal pose, the generated (t, p, q), and the
    DMP's goal error [m] (where its motion ends vs the relocated goal).
    """
    from handlfd.generalization.dmp import learn_segment_dmps

    if dmps is None:
        dmps = learn_segment_dmps(demo, labels)
    before, after = step_frames(original), step_frames(adapted)
    out: list[dict[str, Any]] = []
    start = None
    for seg_dmp, F0, F1 in zip(dmps, before, after, strict=True):
        T_end = transform_from_pq(seg_dmp.p[-1], seg_dmp.q[-1])
        goal = F1 @ invert_transform(F0) @ T_end
        t, p, q = seg_dmp.generate(start=start, goal=goal)
        out.append(
            {
                "skill": seg_dmp.skill,
                "object": seg_dmp.object,
                "goal": goal,
                "dmp": seg_dmp,
                "generated": (t, p, q),
                "goal_error_m": float(np.linalg.norm(p[-1] - goal[:3, 3])),
            }
        )
        start = goal
    return out
