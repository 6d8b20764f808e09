"""What a run on the simulated arm leaves: ExecutionResult (its events, one record per
program step), execution.json (and its schema), joint_trajectory.csv, video.mp4."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Self

import numpy as np
from numpy.typing import NDArray

from handlfd.simulation.events import Event
from handlfd.simulation.scene import (
    CUBE_HALF_M,
)

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class StepRecord:
    """What a program step ran and how near the TCP came to where the plan ends it."""

    step: int
    #: The step as a user reads it ("stack cube 3 onto cube 1").
    what: str | None
    #: What moved the arm in the step's travels ("planner", "dmp", "... (corrected)"), and
    #: why a generated motion was replaced by the planner's.
    motion: str | None
    motion_note: str | None
    #: How far [m] the generated motion's own end was from its goal (the worst travel).
    generated_end_error_m: float | None
    #: How near [m] the TCP came to the step's planned end; whether within STEP_TOL_M.
    end_error_m: float
    reached: bool

    def to_json(self) -> dict[str, Any]:
        """The step as ``execution.json`` holds it."""
        return {
            "step": self.step,
            "what": self.what,
            "motion": self.motion,
            "motion_note": self.motion_note,
            "generated_end_error_m": self.generated_end_error_m,
            "end_error_m": self.end_error_m,
            "reached": self.reached,
        }

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> Self:
        """The step of its ``execution.json`` dict."""
        return cls(**{k: data[k] for k in cls.__dataclass_fields__})


@dataclass
class ExecutionResult:
    mode: str
    success: bool
    objects: dict[str, dict[str, Any]]
    path_length_m: float
    sim_time_s: float
    wall_time_s: float
    events: list[Event] = field(default_factory=list)
    joint_trajectory: FloatArray = field(default_factory=lambda: np.zeros((0, 9)))
    #: Per program step: what it is, which motion its travel ran (and why not the generated
    #: one), how far the generated motion's end was from the goal, how far the TCP ended
    #: from where the plan ends the step, and whether it reached it (within STEP_TOL_M).
    steps: list[StepRecord] = field(default_factory=list)
    #: The part of ``path_length_m`` that corrections added (pushes again, grasps made
    #: again, the ways back to the plan).
    correction_path_m: float = 0.0

    def to_json(self) -> dict[str, Any]:
        return {
            "mode": self.mode,
            "success": self.success,
            "objects": self.objects,
            "steps": [st.to_json() for st in self.steps],
            "path_length_m": self.path_length_m,
            "correction_path_m": self.correction_path_m,
            "sim_time_s": self.sim_time_s,
            "wall_time_s": self.wall_time_s,
            "events": [e.to_json() for e in self.events],
        }


def _at_rest(p: FloatArray) -> FloatArray:
    """A cube's marker position at the end of a demonstration, its height the nearest a cube
    can rest at (on the table, or on one, two ... cubes): the camera's height of a cube
    stacked and hidden under the hand was 2 cm off (harsh noise at 4 Hz, seed 488001)."""
    top = 2 * CUBE_HALF_M
    level = max(0.0, float(np.round((p[2] - top) / top))) if np.isfinite(p[2]) else 0.0
    return np.array([p[0], p[1], top * (1.0 + level)]) if np.isfinite(p[2]) else p


def execution_schema() -> dict[str, Any]:
    """The JSON schema of ``execution.json`` (:meth:`ExecutionResult.to_json`)."""
    from importlib import resources

    text = resources.files("handlfd.simulation").joinpath("execution.schema.json").read_text()
    return json.loads(text)  # type: ignore[no-any-return]


def write_execution(stage: Path, result: ExecutionResult, video: Any = None) -> list[str]:
    """execution.json, joint_trajectory.csv (and, given its recorder, video.mp4) of a run
    into folder ``stage``; the names written."""
    (stage / "execution.json").write_text(json.dumps(result.to_json(), indent=2) + "\n")
    header = "t_s," + ",".join(f"joint{i}_rad" for i in range(1, 8)) + ",gripper_opening_m"
    np.savetxt(
        stage / "joint_trajectory.csv",
        result.joint_trajectory,
        delimiter=",",
        fmt="%.6f",
        header=header,
        comments="",
    )
    written = ["execution.json", "joint_trajectory.csv"]
    if video is not None:
        video.write(stage / "video.mp4")
        written.append("video.mp4")
    return written
