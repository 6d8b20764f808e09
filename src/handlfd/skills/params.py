"""A step's parameters, one frozen dataclass per skill, and its learned motion.

What each skill keeps, in the frame that makes it reusable (thesis 3.9; see
:mod:`handlfd.skills.program`):

=========================  =====================================================================
:class:`PickUp`            ``grasp``: the TCP pose (4, 4) in the object's frame (o_T_h, eq. 3.6)
:class:`Rise`              ``rise_to_z_m``: the height [m] the TCP rises to (move_to, move_with)
:class:`Place`             ``target``: the object's pose (4, 4) in the reference frame
:class:`Stack`             ``onto``: the object below; ``target_in_onto``: the pose in its frame
:class:`Push`              ``displacement_in_object`` (2,) [m] and ``turn_deg`` in its own frame
:class:`Locate`            ``path_in_object`` (n, 4, 4); ``measured_length_m`` where measured
:class:`NoParams`          a skill without parameters (one defined only in a skill config)
=========================  =====================================================================

:class:`StepMotion` is a segment's demonstrated motion as a Cartesian DMP (written by
``handlfd program``; run by :mod:`handlfd.generalization.dmp`).

Arrays are checked and frozen (read-only) at construction; JSON is read and written only
here (:meth:`Params.to_json`, :func:`params_from_json`), in the flat layout of
``program.schema.json``: a step's parameters are keys of the step.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from handlfd.errors import HandlfdError
from handlfd.geometry import pq_from_transform, transform_from_pq

FloatArray = NDArray[np.float64]


class ProgramError(HandlfdError):
    """A task program is malformed or cannot be executed."""


def pose_json(T: FloatArray) -> dict[str, Any]:
    """A pose (4, 4) as ``{"position": [x, y, z], "quaternion": [x, y, z, w]}``."""
    p, q = pq_from_transform(T)
    return {"position": np.round(p, 6).tolist(), "quaternion": np.round(q, 8).tolist()}


def pose_from_json(data: Any, where: str) -> FloatArray:
    """The pose (4, 4) of a ``{"position", "quaternion"}`` object (a clear error if bad)."""
    try:
        p = np.asarray(data["position"], dtype=np.float64)
        q = np.asarray(data["quaternion"], dtype=np.float64)
    except (KeyError, TypeError, ValueError):
        raise ProgramError(
            f"{where} needs 'position' [x, y, z] and 'quaternion' [x, y, z, w]."
        ) from None
    if p.shape != (3,) or q.shape != (4,) or not np.all(np.isfinite(p)) or np.linalg.norm(q) < 1e-6:
        raise ProgramError(f"{where}: position must be 3 numbers and quaternion 4 (not all zero).")
    return transform_from_pq(p, q / np.linalg.norm(q))


def _frozen(x: Any, shape: tuple[int | None, ...], what: str) -> FloatArray:
    try:
        a = np.array(x, dtype=np.float64)  # a copy: the caller's array stays theirs
    except (TypeError, ValueError):
        raise ProgramError(f"{what} must be numbers, not {x!r}.") from None
    if a.ndim != len(shape) or any(
        n is not None and n != m for n, m in zip(shape, a.shape, strict=True)
    ):
        want = "(" + ", ".join("n" if n is None else str(n) for n in shape) + ")"
        raise ProgramError(f"{what} must have shape {want}, not {a.shape}.")
    if not np.all(np.isfinite(a)):
        raise ProgramError(f"{what} must be finite numbers.")
    a.setflags(write=False)
    return a


#: How a parameter is stored: a pose (4, 4), poses (n, 4, 4), a vector of 2, a number, an id.
_SHAPES: dict[str, tuple[int | None, ...]] = {"pose": (4, 4), "poses": (None, 4, 4), "vec2": (2,)}


@dataclass(frozen=True)
class Params:
    """Base of the per-skill parameters: checks and freezes the arrays, reads/writes JSON."""

    skills: ClassVar[tuple[str, ...]] = ()
    #: How each field is stored: "pose" (4, 4), "poses" (n, 4, 4), "vec2" (2,), "number",
    #: "optional number", "id" (a marker id).
    kinds: ClassVar[dict[str, str]] = {}

    def __post_init__(self) -> None:
        for f in fields(self):
            kind, value = self.kinds.get(f.name), getattr(self, f.name)
            what = f"{'/'.join(self.skills) or 'step'} parameter {f.name!r}"
            if kind in _SHAPES:
                object.__setattr__(self, f.name, _frozen(value, _SHAPES[kind], what))
            elif value is None and kind == "optional number":
                continue
            elif kind in ("number", "optional number"):
                if isinstance(value, bool) or not np.isfinite(_number(value, what)):
                    raise ProgramError(f"{what} must be a finite number, not {value!r}.")
                object.__setattr__(self, f.name, float(value))
            elif kind == "id":
                number = _number(value, what)
                if isinstance(value, bool) or not np.isfinite(number) or number != int(number):
                    raise ProgramError(f"{what} must be a marker id, not {value!r}.")
                object.__setattr__(self, f.name, int(value))

    def names(self) -> tuple[str, ...]:
        return tuple(f.name for f in fields(self))

    def to_json(self) -> dict[str, Any]:
        """The parameters as keys of a program step (poses as position + quaternion)."""
        out: dict[str, Any] = {}
        for f in fields(self):
            kind, v = self.kinds.get(f.name), getattr(self, f.name)
            if v is None:
                continue
            if kind == "pose":
                out[f.name] = pose_json(v)
            elif kind == "poses":
                out[f.name] = [pose_json(T) for T in v]
            elif kind in _SHAPES:
                out[f.name] = np.round(v, 6).tolist()
            elif kind == "id":
                out[f.name] = int(v)
            else:
                out[f.name] = v
        return out

    @classmethod
    def from_json(cls, item: dict[str, Any], where: str) -> Params:
        """The parameters among a program step's keys; a clear error for one missing."""
        values: dict[str, Any] = {}
        for f in fields(cls):
            kind = cls.kinds.get(f.name)
            if f.name not in item:
                if kind == "optional number":
                    values[f.name] = None
                    continue
                raise ProgramError(f"{where} lacks its parameter {f.name!r}.")
            v = item[f.name]
            if kind == "pose":
                v = pose_from_json(v, f"{where} {f.name}")
            elif kind == "poses":
                if not isinstance(v, list) or not v:
                    raise ProgramError(f"{where} {f.name} must be a list of poses.")
                v = np.stack([pose_from_json(x, f"{where} {f.name}") for x in v])
            values[f.name] = v
        return cls(**values)


def _number(value: Any, what: str) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ProgramError(f"{what} must be a number, not {value!r}.") from None


@dataclass(frozen=True)
class NoParams(Params):
    """A skill without parameters (one defined only in a skill config)."""


@dataclass(frozen=True)
class PickUp(Params):
    """``grasp``: the TCP pose (4, 4) in the object's frame."""

    skills: ClassVar[tuple[str, ...]] = ("pick_up",)
    kinds: ClassVar[dict[str, str]] = {"grasp": "pose"}
    grasp: FloatArray


@dataclass(frozen=True)
class Rise(Params):
    """``rise_to_z_m``: the TCP height [m] after the rise (reference frame)."""

    skills: ClassVar[tuple[str, ...]] = ("move_to", "move_with")
    kinds: ClassVar[dict[str, str]] = {"rise_to_z_m": "number"}
    rise_to_z_m: float


@dataclass(frozen=True)
class Place(Params):
    """``target``: the object's pose (4, 4) in the reference frame where it is set down."""

    skills: ClassVar[tuple[str, ...]] = ("place",)
    kinds: ClassVar[dict[str, str]] = {"target": "pose"}
    target: FloatArray


@dataclass(frozen=True)
class Stack(Params):
    """``onto``: the marker id of the object below; ``target_in_onto``: the object's pose
    (4, 4) in that object's frame."""

    skills: ClassVar[tuple[str, ...]] = ("stack",)
    kinds: ClassVar[dict[str, str]] = {"onto": "id", "target_in_onto": "pose"}
    onto: int
    target_in_onto: FloatArray


@dataclass(frozen=True)
class Push(Params):
    """``displacement_in_object`` (2,) [m] and ``turn_deg`` [deg]: how the object slides
    and turns, in its own frame at the start of the push."""

    skills: ClassVar[tuple[str, ...]] = ("push",)
    kinds: ClassVar[dict[str, str]] = {"displacement_in_object": "vec2", "turn_deg": "number"}
    displacement_in_object: FloatArray
    turn_deg: float


@dataclass(frozen=True)
class Locate(Params):
    """``path_in_object`` (n, 4, 4): the TCP path in the object's frame; where the glide
    measured it, ``measured_length_m``: the object's length along the glide."""

    skills: ClassVar[tuple[str, ...]] = ("locate",)
    kinds: ClassVar[dict[str, str]] = {
        "path_in_object": "poses",
        "measured_length_m": "optional number",
    }
    path_in_object: FloatArray
    measured_length_m: float | None = None


#: The parameter class of every skill that has parameters.
PARAMS_OF: dict[str, type[Params]] = {
    skill: cls for cls in (PickUp, Rise, Place, Stack, Push, Locate) for skill in cls.skills
}


def params_from_json(skill: str, item: dict[str, Any], where: str) -> Params:
    """A step's parameters from its JSON keys (the skill's class; :class:`NoParams` for a
    skill that has none)."""
    return PARAMS_OF.get(skill, NoParams).from_json(item, where)


MOTION_KIND = "cartesian_dmp"


@dataclass(frozen=True)
class StepMotion:
    """A segment's demonstrated motion as a Cartesian DMP (movement_primitives
    ``CartesianDMP``: position + orientation): its duration [s], basis functions per
    dimension, demonstrated start and goal (position [m], unit quaternion x, y, z, w) and
    forcing-term weights (6 * n_weights: position, then orientation)."""

    duration_s: float
    n_weights: int
    start_position: FloatArray
    start_quaternion: FloatArray
    goal_position: FloatArray
    goal_quaternion: FloatArray
    weights: FloatArray
    kind: str = MOTION_KIND

    def __post_init__(self) -> None:
        what = "the motion"
        if self.kind != MOTION_KIND:
            raise ProgramError(f"{what}: kind must be {MOTION_KIND!r}")
        n = int(self.n_weights)
        for name, shape in (
            ("start_position", (3,)),
            ("start_quaternion", (4,)),
            ("goal_position", (3,)),
            ("goal_quaternion", (4,)),
            ("weights", (6 * n,)),
        ):
            object.__setattr__(self, name, _frozen(getattr(self, name), shape, f"{what} {name}"))
        if not (float(self.duration_s) > 0 and n > 0):
            raise ProgramError(f"{what} needs duration_s > 0 and 6 x n_weights weights")
        object.__setattr__(self, "duration_s", float(self.duration_s))
        object.__setattr__(self, "n_weights", n)

    def to_json(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "duration_s": self.duration_s,
            "n_weights": self.n_weights,
            "start": {
                "position": self.start_position.tolist(),
                "quaternion": self.start_quaternion.tolist(),
            },
            "goal": {
                "position": self.goal_position.tolist(),
                "quaternion": self.goal_quaternion.tolist(),
            },
            "weights": self.weights.tolist(),
        }

    @classmethod
    def from_json(cls, motion: Any, where: str = "step") -> StepMotion:
        """A step's ``motion`` object (one sentence naming what is wrong with it)."""
        try:
            if motion.get("kind") != MOTION_KIND:
                raise ValueError(f"kind must be {MOTION_KIND!r}")
            ends = []
            for key in ("start", "goal"):
                p = np.asarray(motion[key]["position"], dtype=np.float64)
                q = np.asarray(motion[key]["quaternion"], dtype=np.float64)
                if p.shape != (3,) or q.shape != (4,) or not np.isfinite(np.linalg.norm(q)):
                    raise ValueError(
                        f"{key} needs a position [x, y, z] and a quaternion [x, y, z, w]"
                    )
                ends += [p, q]
            n = int(motion["n_weights"])
            weights = np.asarray(motion["weights"], dtype=np.float64)
            if not (float(motion["duration_s"]) > 0 and n > 0 and weights.shape == (6 * n,)):
                raise ValueError("needs duration_s > 0 and 6 x n_weights weights")
            if not np.all(np.isfinite(weights)):
                raise ValueError("weights must be finite numbers")
            return cls(float(motion["duration_s"]), n, *ends, weights)
        except (AttributeError, KeyError, TypeError, ValueError, ProgramError) as exc:
            raise ProgramError(
                f"{where}: bad 'motion' ({exc}); delete it to let the robot plan the motion, "
                "or re-create the program with `handlfd program`."
            ) from None
