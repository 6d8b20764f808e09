"""What a run on the simulated arm leaves: ExecutionResult (its events, one record per
program step), execution.json (and its schema), joint_trajectory.csv (the commands),
robot_state.npz (what the arm and the cubes measured, :class:`RunState`), video.mp4."""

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


#: The run folder's file of what was measured per control step (:class:`RunState`).
ROBOT_STATE_FILE = "robot_state.npz"


class RunState:
    """What the simulated arm and cubes measured at each control step (the commands are
    ``joint_trajectory``): :meth:`arrays` gives them as ``robot_state.npz`` holds them.

    ``t`` (T,) [s]; ``q_arm`` (T, 7) joint positions [rad]; ``gripper_m`` (T,) the
    fingers' opening [m]; ``p_tcp`` (T, 3) [m] and ``q_tcp`` (T, 4) (x, y, z, w) the TCP
    pose; ``object_ids`` (K,) the cubes' marker ids; ``p_obj`` (T, K, 3) [m] and ``q_obj``
    (T, K, 4) (x, y, z, w) each cube's centre pose; ``robot_xml`` the arm's MJCF file
    ("": the bundled iiwa 14). Frame: the world (the table's, which is the
    demonstration's reference frame); quaternions sign-continuous in time.
    """

    def __init__(self, object_ids: list[int], model: Any, robot_xml: str | None = None) -> None:
        self.robot_xml = robot_xml or ""
        self.object_ids = np.array(object_ids, dtype=np.int64)
        self._bodies = np.array([model.body(f"cube{m}").id for m in object_ids], dtype=np.int64)
        self._tcp = model.site("tcp").id
        self._rows: list[FloatArray] = []

    def record(self, data: Any, arm_qpos: FloatArray, finger_qpos: list[int]) -> None:
        """The state of ``data`` now (its arm joints at ``arm_qpos``, fingers at
        ``finger_qpos`` in ``data.qpos``)."""
        self._rows.append(
            np.concatenate(
                [
                    [data.time],
                    data.qpos[arm_qpos],
                    [data.qpos[finger_qpos].sum()],
                    data.site_xpos[self._tcp],
                    data.site_xmat[self._tcp],
                    data.xpos[self._bodies].ravel(),
                    data.xquat[self._bodies].ravel(),
                ]
            )
        )

    def arrays(self) -> dict[str, Any]:
        """The recorded states as arrays (the names of ``robot_state.npz``)."""
        from handlfd.geometry import quat_from_matrix

        k = self.object_ids.size
        rows = np.array(self._rows).reshape(len(self._rows), 1 + 7 + 1 + 3 + 9 + 7 * k)
        n = rows.shape[0]
        q_obj = rows[:, 21 + 3 * k :].reshape(n, k, 4)[..., [1, 2, 3, 0]]  # MuJoCo's w first
        return {
            "t": rows[:, 0],
            "q_arm": rows[:, 1:8],
            "gripper_m": rows[:, 8],
            "p_tcp": rows[:, 9:12],
            "q_tcp": _continuous(quat_from_matrix(rows[:, 12:21].reshape(n, 3, 3))),
            "object_ids": self.object_ids,
            "robot_xml": np.array(self.robot_xml),
            "p_obj": rows[:, 21 : 21 + 3 * k].reshape(n, k, 3),
            "q_obj": np.stack([_continuous(q_obj[:, j]) for j in range(k)], axis=1) if k else q_obj,
        }


def _continuous(q: FloatArray) -> FloatArray:
    """Quaternions (n, 4) with their signs flipped so that each is in the hemisphere of the
    one before (q and -q are one rotation; a trajectory should not jump between them)."""
    if q.shape[0] < 2:
        return q
    dots = np.sum(q[1:] * q[:-1], axis=1)
    signs = np.cumprod(np.concatenate([[1.0], np.where(dots < 0, -1.0, 1.0)]))
    return q * signs[:, None]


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
    #: What the arm and the cubes measured per control step (``robot_state.npz``), the
    #: names of :meth:`RunState.arrays`; None when the run did not record it.
    state: dict[str, Any] | None = None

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


#: A cube this near [m, horizontally] another, lower one rests on it.
ON_TOP_M = 0.045


def _at_rest(p: FloatArray) -> FloatArray:
    """The cubes' marker positions (K, 3) at the end of a demonstration, each height the
    nearest a cube can rest at there: on the table, or on the cubes under it (one level
    above the highest of them). The camera's height of a cube stacked and hidden under the
    hand was 2 cm off (harsh noise at 4 Hz, seed 488001); of one lost while the hand
    lowered it onto another, 4.3 cm above its place, nearer two cubes up than one, with
    one cube under it (harsh noise at 15 Hz, seed 590000 of benchmarks/bench_unseen.py)."""
    top = 2 * CUBE_HALF_M
    out = np.array(p, dtype=float)
    levels: dict[int, int] = {}
    for k in np.argsort(np.nan_to_num(out[:, 2], nan=np.inf)):
        if not np.isfinite(out[k, 2]):
            continue
        under = [
            level
            for j, level in levels.items()
            if np.linalg.norm(out[j, :2] - out[k, :2]) < ON_TOP_M and out[j, 2] < out[k, 2]
        ]
        nearest = max(0, round((float(out[k, 2]) - top) / top))
        levels[int(k)] = min(nearest, max(under, default=-1) + 1)
        out[k, 2] = top * (1 + levels[int(k)])
    return out


def execution_schema() -> dict[str, Any]:
    """The JSON schema of ``execution.json`` (:meth:`ExecutionResult.to_json`)."""
    from importlib import resources

    text = resources.files("handlfd.simulation").joinpath("execution.schema.json").read_text()
    return json.loads(text)  # type: ignore[no-any-return]


def write_execution(stage: Path, result: ExecutionResult, video: Any = None) -> list[str]:
    """execution.json, joint_trajectory.csv, robot_state.npz (when the run recorded it)
    and, given its recorder, video.mp4 of a run into folder ``stage``; the names written."""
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
    if result.state is not None:
        from handlfd.recording.csvtable import write_npz_atomic

        write_npz_atomic(stage / ROBOT_STATE_FILE, dict(result.state), compress=False)
        written.append(ROBOT_STATE_FILE)
    if video is not None:
        video.write(stage / "video.mp4")
        written.append("video.mp4")
    return written
