"""What the workflow hands from one step to the next: a demonstration taught, a task adapted."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

if TYPE_CHECKING:
    from handlfd.generalization.dmp import SegmentDMP
    from handlfd.generalization.relocation import GoalError
    from handlfd.processing import Demonstration, Processed
    from handlfd.recording import Labels, Recording
    from handlfd.simulation.executor import MotionSource
    from handlfd.skills.program import Program

Motion = Literal["planner", "dmp", "tpgmm"]
MOTIONS: tuple[Motion, ...] = ("planner", "dmp", "tpgmm")
#: Where a step says something once (a note for stderr): how the reference frame was
#: found, an optional package missing.
Say = Callable[[str], None]
#: marker -> (dx, dy [m], dyaw [deg])
Moves = dict[int, tuple[float, float, float]]


def _quiet(_: str) -> None:
    return None


@dataclass(frozen=True)
class Taught:
    """A demonstration turned into a task: what each stage made of it.

    ``program``: None when not asked for; ``dmps``: the segments' DMPs, attached to the
    program's steps (None when not learned: not asked for, or movement-primitives is
    missing; the planner then moves the arm)."""

    recording: Recording
    processed: Processed
    labels: Labels
    program: Program | None = None
    dmps: list[SegmentDMP] | None = None

    @property
    def demo(self) -> Demonstration:
        return self.processed.demonstration


@dataclass(frozen=True)
class Adapted:
    """A task program moved to new object poses, and what moves the arm in it.

    ``original``: the program before the moves; ``motions``: the generated motions (None:
    the planner's), named ``motion``. With the demonstration at hand, ``dmp_goal_errors``
    and ``tpgmm_goal_errors``: each segment's generated end point against its relocated
    goal (thesis eq. 3.7), and ``dmp_paths``: (DMP, generated path) per segment."""

    original: Program
    program: Program
    moves: Moves
    motion: Motion
    motions: MotionSource | None
    dmp_goal_errors: list[GoalError] | None = None
    tpgmm_goal_errors: list[GoalError] | None = None
    dmp_paths: list[tuple[SegmentDMP, Any]] | None = None
