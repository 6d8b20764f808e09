"""What happened in a run on the simulated arm: one frozen dataclass per kind of event.

Every event has the simulated time ``t`` [s] it happened at and the ``object`` (a cube's
marker id) it concerns, if any. ``to_json()`` gives the event as ``execution.json`` holds
it (the name under ``"event"``, the keys in their order there, values rounded where the
run rounds them); :func:`event_from_json` reads one back. Lengths are in metres, times in
seconds.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, ClassVar, Literal, Self

from handlfd.generalization.relocation import GoalError


@dataclass(frozen=True, kw_only=True)
class Event:
    """Something that happened at simulated time ``t`` [s] to ``object`` (None: the robot's)."""

    t: float
    object: int | None = None
    #: The event's name in ``execution.json`` (the kinds whose name does not vary).
    EVENT: ClassVar[str] = ""

    @property
    def name(self) -> str:
        """The event's name in ``execution.json`` (``"push result"``, ``"start grasp"``)."""
        return self.EVENT

    def to_json(self) -> dict[str, Any]:
        """The event as ``execution.json`` holds it: time, name, object, then the kind's
        own fields in the order they are declared (a kind laid out otherwise says so)."""
        out: dict[str, Any] = {"t": self.t, "event": self.name, "object": self.object}
        for f in dataclasses.fields(self):
            if f.name not in ("t", "object"):
                out[f.name] = getattr(self, f.name)
        return out

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> Self:
        """The event of its ``execution.json`` dict (a field missing there: its default)."""
        values = {
            f.name: data[f.name]
            for f in dataclasses.fields(cls)
            if f.name in data or f.default is dataclasses.MISSING
        }
        return cls(**values)


@dataclass(frozen=True, kw_only=True)
class RobotBase(Event):
    """Where the robot base stands [m] and its yaw [deg] (first event of every run)."""

    base_xyz: tuple[float, ...]
    base_yaw_deg: float
    EVENT: ClassVar[str] = "robot base"

    def to_json(self) -> dict[str, Any]:
        return {
            "t": self.t,
            "event": self.name,
            "base_xyz": list(self.base_xyz),
            "base_yaw_deg": self.base_yaw_deg,
        }

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> Self:
        return cls(t=data["t"], base_xyz=tuple(data["base_xyz"]), base_yaw_deg=data["base_yaw_deg"])


@dataclass(frozen=True, kw_only=True)
class ArmTableCollision(Event):
    """An arm link or the gripper's palm touched the table (the first time only)."""

    EVENT: ClassVar[str] = "arm-table collision"

    def to_json(self) -> dict[str, Any]:
        return {"t": self.t, "event": self.name}


@dataclass(frozen=True, kw_only=True)
class PhaseStart(Event):
    """A phase of the plan (or a correction) starts; ``generated``: a travel runs a
    generated motion (True), the planner's although one was given (False), or neither."""

    phase: str
    generated: bool | None = None

    @property
    def name(self) -> str:
        return f"start {self.phase}"

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"t": self.t, "event": self.name, "object": self.object}
        if self.generated is not None:
            out["generated"] = self.generated
        return out

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> Self:
        return cls(
            t=data["t"],
            object=data.get("object"),
            phase=data["event"].removeprefix("start "),
            generated=data.get("generated"),
        )


@dataclass(frozen=True, kw_only=True)
class ClampedToReach(Event):
    """Poses of a phase out of the arm's reach were pulled into it (``poses`` of them, by up
    to ``moved_m``), or a locate glide, or a push's run-up behind its cube, was shortened
    by ``shortened_m``, or a push's fingers lean ``leaned_deg`` towards the robot base."""

    step: int | None
    phase: str
    poses: int
    moved_m: float
    shortened_m: float
    leaned_deg: float = 0.0
    EVENT: ClassVar[str] = "clamped to reach"

    @property
    def shortened(self) -> str:
        """What was shortened, as a user reads it: "run-up" or "glide"."""
        return "run-up" if self.phase == "push" else "glide"

    def sentence(self) -> str:
        """The step and how it was fitted to the reach, as the console and the Robot panel
        say it: "step 4 (push) out of the arm's reach: run-up shortened by 36 mm"."""
        what = []
        if self.shortened_m:
            what.append(f"{self.shortened} shortened by {1000 * self.shortened_m:.0f} mm")
        if self.leaned_deg:
            what.append(f"fingers leaned {self.leaned_deg:.0f} deg towards the robot base")
        if self.poses:
            moved = f"{1000 * self.moved_m:.0f} mm"
            what.append(f"{self.poses} poses pulled into reach by up to {moved}")
        return f"step {self.step} ({self.phase}) out of the arm's reach: " + ", ".join(what)

    def to_json(self) -> dict[str, Any]:
        return {
            "t": self.t,
            "event": self.name,
            "step": self.step,
            "phase": self.phase,
            "object": self.object,
            "poses": self.poses,
            "moved_m": self.moved_m,
            "shortened_m": self.shortened_m,
            "leaned_deg": self.leaned_deg,
        }


@dataclass(frozen=True, kw_only=True)
class Clearance(Event):
    """The least distance ``least_m`` (rounded to 0.01 mm) the robot kept in a phase from
    the cubes it does not handle, against the plan's ``planned_m``."""

    phase: str
    least_m: float
    planned_m: float | None
    EVENT: ClassVar[str] = "clearance"

    def to_json(self) -> dict[str, Any]:
        return {
            "t": self.t,
            "event": self.name,
            "phase": self.phase,
            "object": self.object,
            "least_m": self.least_m,
            "planned_m": self.planned_m,
        }


@dataclass(frozen=True, kw_only=True)
class Waited(Event):
    """The robot waited ``waited_s`` for a grasp or release to settle: ``secure`` when the
    fingers came to rest, a timeout otherwise."""

    wait_for: Literal["grasp", "release"]
    secure: bool
    waited_s: float

    @property
    def name(self) -> str:
        return f"{self.wait_for} {'secure' if self.secure else 'timeout'}"

    def to_json(self) -> dict[str, Any]:
        return {"t": self.t, "event": self.name, "waited_s": self.waited_s, "object": self.object}

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> Self:
        wait_for, outcome = data["event"].rsplit(" ", 1)
        return cls(
            t=data["t"],
            object=data.get("object"),
            wait_for=wait_for,
            secure=outcome == "secure",
            waited_s=data["waited_s"],
        )


@dataclass(frozen=True, kw_only=True)
class CorrectionOutOfReach(Event):
    """A correction of the object could not be made: ``reason`` (out of the arm's reach)."""

    correction: str
    reason: str
    EVENT: ClassVar[str] = "correction out of reach"


@dataclass(frozen=True, kw_only=True)
class CorrectionBlocked(Event):
    """A corrective push was not made (``reason``: a cube in the way); the pushed cube
    stays ``error_m`` (rounded to 0.01 mm) from its target."""

    correction: str
    reason: str
    error_m: float
    EVENT: ClassVar[str] = "correction blocked"


@dataclass(frozen=True, kw_only=True)
class CorrectivePush(Event):
    """A cube ``error_m`` (rounded to 0.01 mm) off its target is pushed again; out of the
    arm's reach upright, with its fingers leaned ``leaned_deg`` towards the robot base."""

    attempt: int
    error_m: float
    leaned_deg: float = 0.0
    EVENT: ClassVar[str] = "corrective push"


@dataclass(frozen=True, kw_only=True)
class CorrectivePlace(Event):
    """A pushed cube ``error_m`` (rounded to 0.01 mm) off its target that no push could
    correct (out of reach or blocked) is picked up and set down on its target."""

    error_m: float
    EVENT: ClassVar[str] = "corrective place"


@dataclass(frozen=True, kw_only=True)
class PushLeaned(Event):
    """A push whose palm would clip the top of cube ``clears`` (a stack beside it) with
    its fingers upright leans them ``leaned_deg`` towards that cube: the palm and the
    wrist move away from it."""

    step: int | None
    clears: int
    leaned_deg: float
    EVENT: ClassVar[str] = "push leaned"

    def sentence(self) -> str:
        """As the console and the Robot panel say it."""
        return (
            f"step {self.step} (push cube {self.object}): the fingers leaned "
            f"{self.leaned_deg:.0f} deg towards cube {self.clears}, the palm clear of its top"
        )


@dataclass(frozen=True, kw_only=True)
class PushReplanned(Event):
    """A push planned again on the cubes as they are seen before it starts: its cube was
    ``moved_m`` (rounded to 0.01 mm) from where the plan expected it (a push before it left
    it off)."""

    moved_m: float
    EVENT: ClassVar[str] = "push replanned"


@dataclass(frozen=True, kw_only=True)
class PushResult(Event):
    """Where a push left its cube: ``error_m`` (rounded to 0.01 mm) from its target, after
    ``corrections`` corrective pushes."""

    error_m: float
    corrections: int
    EVENT: ClassVar[str] = "push result"


@dataclass(frozen=True, kw_only=True)
class GraspRetry(Event):
    """A grasp that does not hold (``reason``) is made again."""

    attempt: int
    reason: str
    EVENT: ClassVar[str] = "grasp retry"


@dataclass(frozen=True, kw_only=True)
class DroppedOffTable(Event):
    """A cube ended below the table's top."""

    EVENT: ClassVar[str] = "dropped off the table"


@dataclass(frozen=True, kw_only=True)
class GoalErrors(Event):
    """Each segment's generated end point against its relocated goal (an adapted run)."""

    segments: tuple[GoalError, ...]

    def to_json(self) -> dict[str, Any]:
        return {"t": self.t, "event": self.name, "segments": [s.to_json() for s in self.segments]}

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> Self:
        segments = tuple(GoalError.from_json(s) for s in data["segments"])
        return cls(t=data["t"], segments=segments)


@dataclass(frozen=True, kw_only=True)
class DmpGoalErrors(GoalErrors):
    """The DMPs' end points against the relocated goals."""

    EVENT: ClassVar[str] = "dmp goal errors"


@dataclass(frozen=True, kw_only=True)
class TpgmmGoalErrors(GoalErrors):
    """The TP-GMM's end points against the relocated goals."""

    EVENT: ClassVar[str] = "tpgmm goal errors"


_BY_NAME: dict[str, type[Event]] = {
    kind.EVENT: kind
    for kind in (
        RobotBase,
        ArmTableCollision,
        ClampedToReach,
        Clearance,
        CorrectionOutOfReach,
        CorrectionBlocked,
        CorrectivePush,
        CorrectivePlace,
        PushLeaned,
        PushReplanned,
        PushResult,
        GraspRetry,
        DroppedOffTable,
        DmpGoalErrors,
        TpgmmGoalErrors,
    )
}


def event_from_json(data: dict[str, Any]) -> Event:
    """The event of its ``execution.json`` dict.

    Raises
    ------
    ValueError
        When ``data`` names no kind of event this version knows.
    """
    name = data.get("event")
    if not isinstance(name, str):
        raise ValueError(f"an event without a name: {data!r}")
    if name.startswith("start "):
        return PhaseStart.from_json(data)
    if name.endswith((" secure", " timeout")):
        return Waited.from_json(data)
    if name not in _BY_NAME:
        raise ValueError(f"no event is named {name!r}; known: {', '.join(sorted(_BY_NAME))}")
    return _BY_NAME[name].from_json(data)
