"""The task program: a demonstration as an editable list of skill instances.

Each step names its skill and object and keeps its parameters in the frame
that makes them reusable (thesis 3.9), one frozen dataclass per skill
(:mod:`handlfd.skills.params`): the grasp in the object's frame, the height of a rise,
a place target in the reference frame, a stack target in the frame of the object below,
a push's displacement and turn in the object's own frame, a locate glide in the object's
frame. A step may also carry its segment's demonstrated motion as a Cartesian DMP
(:class:`~handlfd.skills.params.StepMotion`, written by ``handlfd program``), which the
robot runs from where it is to the goal the executor sets.

Objects are listed with their initial pose (marker position, heading). Moving
an object (relocation) changes only its initial pose: every parameter in its
frame follows, a place target in the reference frame stays put.

JSON schema: ``program.schema.json`` beside this file (``handlfd.program/1``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from handlfd.errors import HandlfdError
from handlfd.geometry import (
    invert_transform,
    rot_z,
    transform_from_pq,
    transform_from_Rp,
    yaw_from_matrix,
)
from handlfd.segmentation.unknown import unknown_sentence, unknown_spans
from handlfd.skills.params import (
    PARAMS_OF,
    Locate,
    NoParams,
    Params,
    PickUp,
    Place,
    ProgramError,
    Push,
    Rise,
    Stack,
    StepMotion,
    params_from_json,
    pose_from_json,
    pose_json,
)
from handlfd.vocabulary import SkillConfig, default_skill_config

if TYPE_CHECKING:
    from handlfd.processing import Demonstration
    from handlfd.recording import Labels, Segment

FloatArray = NDArray[np.float64]
SCHEMA = "handlfd.program/1"
P = TypeVar("P", bound=Params)


def upright_pose(position: FloatArray, yaw: float) -> FloatArray:
    """Marker pose (4, 4) of an upright cube: z up, heading ``yaw`` [rad]."""
    return transform_from_Rp(rot_z(yaw), np.asarray(position, dtype=np.float64))


def upright_pose_from_quat(position: FloatArray, q_xyzw: FloatArray) -> FloatArray:
    """The upright marker pose of a cube measured at ``position`` with orientation ``q``: its
    heading is kept, whichever of its axes points up (a cube may lie on any face)."""
    from handlfd.geometry import matrix_from_quat

    R = matrix_from_quat(q_xyzw)
    up_axis = int(np.argmax(np.abs(R[2])))
    heading = R[:, (up_axis + 1) % 3]
    return upright_pose(position, float(np.arctan2(heading[1], heading[0])))


#: Objects are cubes of this size [m] (the recording format's 6 cm cubes, their marker on
#: top): a set-down cube's marker is this high above what supports it.
CUBE_SIZE_M = 0.06


@dataclass(frozen=True)
class WorldState:
    """The objects at one moment of a task (see :meth:`Program.states`)."""

    poses: dict[int, FloatArray]
    """Marker pose (4, 4) of every object; a held object's where it was taken."""
    held: int | None
    on_top: dict[int, int]
    """Object -> the object it stands on."""


@dataclass(frozen=True)
class Step:
    """One skill instance: its skill, object, parameters (the skill's
    :class:`~handlfd.skills.params.Params`), demonstrated duration [s] and, when learned,
    its segment's motion."""

    skill: str
    object: int | None
    params: Params = field(default_factory=NoParams)
    duration_s: float = 0.0
    motion: StepMotion | None = None

    def params_as(self, cls: type[P]) -> P:
        """The step's parameters as the skill's class (an error naming the step if not)."""
        if not isinstance(self.params, cls):
            raise ProgramError(
                f"a {self.skill} step has {type(self.params).__name__} parameters, "
                f"not {cls.__name__}."
            )
        return self.params

    def to_json(self) -> dict[str, Any]:
        item: dict[str, Any] = {"skill": self.skill, "object": self.object}
        item.update(self.params.to_json())
        if self.motion is not None:
            item["motion"] = self.motion.to_json()
        item["duration_s"] = round(float(self.duration_s), 3)
        return item


@dataclass
class Program:
    """Objects (initial upright marker poses) and the steps."""

    objects: dict[int, FloatArray]  # marker id -> (4, 4) pose in the reference frame
    steps: list[Step]
    start_tcp: FloatArray  # (4, 4) TCP pose at the start
    source: str = ""
    meta: dict[str, Any] = field(default_factory=dict)

    # -- JSON ---------------------------------------------------------------
    def to_json(self) -> dict[str, Any]:
        objects = {}
        for marker, T in sorted(self.objects.items()):
            objects[str(marker)] = {
                "position": np.round(T[:3, 3], 6).tolist(),
                "yaw_deg": round(float(np.degrees(yaw_from_matrix(T[:3, :3]))), 4),
            }
        return {
            "schema": SCHEMA,
            "source": self.source,
            "start_tcp": pose_json(self.start_tcp),
            "objects": objects,
            "steps": [s.to_json() for s in self.steps],
            "meta": self.meta,
        }

    def save(self, path: str | Path) -> Path:
        from handlfd.recording.csvtable import write_text_atomic

        path = Path(path)
        write_text_atomic(path, json.dumps(self.to_json(), indent=2) + "\n")
        return path

    @classmethod
    def from_json(
        cls, data: Any, *, config: SkillConfig | None = None, source: str = "program"
    ) -> Program:
        config = config or default_skill_config()
        if not isinstance(data, dict) or data.get("schema") != SCHEMA:
            raise ProgramError(f"{source} is not a handlfd program (schema {SCHEMA}).")
        objects: dict[int, FloatArray] = {}
        for key, obj in dict(data.get("objects", {})).items():
            try:
                marker = int(key)
                pos = np.asarray(obj["position"], dtype=np.float64)
                yaw = np.radians(float(obj.get("yaw_deg", 0.0)))
            except (KeyError, TypeError, ValueError):
                raise ProgramError(
                    f"{source}: object {key!r} needs a marker id, 'position' and 'yaw_deg'."
                ) from None
            if pos.shape != (3,):
                raise ProgramError(f"{source}: object {key} position must be [x, y, z].")
            objects[marker] = upright_pose(pos, yaw)
        steps: list[Step] = []
        for i, item in enumerate(data.get("steps", [])):
            where = f"{source} step {i + 1}"
            if not isinstance(item, dict) or "skill" not in item:
                raise ProgramError(f"{where} needs a 'skill'.")
            skill = item["skill"]
            if skill not in config.skills:
                raise ProgramError(
                    f"{where}: unknown skill {skill!r}; known: {', '.join(config.names)}."
                )
            obj = item.get("object")
            if obj is not None and int(obj) not in objects:
                raise ProgramError(
                    f"{where} names object {obj}, which the program does not list "
                    f"(objects: {', '.join(map(str, sorted(objects))) or 'none'})."
                )
            known = {"skill", "object", "duration_s", "motion"}
            cls_params = PARAMS_OF.get(skill, NoParams)
            extra = sorted(set(item) - known - {f for f in cls_params.__dataclass_fields__})
            if extra:
                raise ProgramError(
                    f"{where}: unknown key {extra[0]!r} for a {skill} step; it takes "
                    + (", ".join(cls_params.__dataclass_fields__) or "no parameters")
                    + ", 'motion' and 'duration_s'."
                )
            motion = item.get("motion")
            steps.append(
                Step(
                    skill,
                    None if obj is None else int(obj),
                    params_from_json(skill, item, where),
                    float(item.get("duration_s", 0.0)),
                    None if motion is None else StepMotion.from_json(motion, where),
                )
            )
        program = cls(
            objects,
            steps,
            pose_from_json(data.get("start_tcp"), f"{source} start_tcp"),
            str(data.get("source", "")),
            dict(data.get("meta", {})),
        )
        program.check(config, source=source)
        return program

    @classmethod
    def load(cls, path: str | Path, config: SkillConfig | None = None) -> Program:
        path = Path(path)
        if not path.is_file():
            raise ProgramError(f"{path} does not exist; write one with `handlfd program`.")
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ProgramError(f"{path} is not valid JSON ({exc}).") from None
        return cls.from_json(data, config=config, source=str(path))

    # -- checks and the symbolic forward model -------------------------------

    def check(self, config: SkillConfig | None = None, *, source: str = "program") -> None:
        """Raise :class:`ProgramError` for grammar violations, missing parameters, bad objects."""
        config = config or default_skill_config()
        problem = config.sequence_problem([s.skill for s in self.steps])
        if problem:
            raise ProgramError(f"{source}: {problem}; fix the order of the steps.")
        held: int | None = None
        for i, s in enumerate(self.steps):
            where = f"{source} step {i + 1} ({s.skill})"
            wanted = PARAMS_OF.get(s.skill, NoParams)
            if not isinstance(s.params, wanted):
                first = next(iter(wanted.__dataclass_fields__), None)
                lack = f"lacks its parameter {first!r}" if first else "takes no parameters"
                raise ProgramError(f"{where} {lack}.")
            if (
                s.skill in ("pick_up", "push", "locate", "place", "stack", "move_with")
                and s.object is None
            ):
                raise ProgramError(f"{where} needs an object.")
            if s.skill == "pick_up":
                held = s.object
            elif s.skill in ("move_with", "place", "stack") and s.object != held:
                raise ProgramError(f"{where} acts on object {s.object} but the hand holds {held}.")
            if isinstance(s.params, Stack) and s.params.onto not in self.objects:
                raise ProgramError(
                    f"{where} stacks onto object {s.params.onto}, which is not listed."
                )
            if s.skill in ("place", "stack"):
                held = None

    def states(self) -> list[WorldState]:
        """The forward model of the task: the world before the first step and after each
        step, if every step succeeds (``len(steps) + 1`` states, reference frame).

        The one place the effect of every skill is written: ``pick_up`` takes the object
        into the hand (its pose stays where it was taken until it is set down), ``place``
        sets it on the table and ``stack`` on the object below (both resting upright: the
        height is what supports it, not what the demonstration measured), ``push`` slides
        it (and whatever stands on it) by its displacement and turn; the rest move nothing.
        The planner, the success checks, relocation and the benchmarks all read it.
        """
        poses = {k: T.copy() for k, T in self.objects.items()}
        on_top: dict[int, int] = {}
        held: int | None = None
        out = [WorldState(dict(poses), held, dict(on_top))]
        for s in self.steps:
            if s.skill == "pick_up":
                held = s.object
                on_top.pop(s.object, None)  # type: ignore[arg-type]
            elif s.skill in ("place", "stack"):
                poses[s.object] = self.place_pose(s, poses)  # type: ignore[index]
                if isinstance(s.params, Stack):
                    on_top[s.object] = s.params.onto  # type: ignore[index]
                held = None
            elif s.skill == "push":
                moved = self.pushed_pose(s, poses)
                delta = moved @ invert_transform(poses[s.object])  # type: ignore[index]
                for k in [s.object, *[u for u, low in on_top.items() if low == s.object]]:
                    poses[k] = delta @ poses[k]  # type: ignore[index]
            out.append(WorldState(dict(poses), held, dict(on_top)))
        return out

    def pose_history(self) -> list[dict[int, FloatArray]]:
        """Every object's marker pose before the first step and after each step
        (:meth:`states`' poses)."""
        return [state.poses for state in self.states()]

    def object_sizes(self) -> dict[int, float]:
        """Footprint half sizes [m] that locate steps measured (the longest per object)."""
        out: dict[int, float] = {}
        for s in self.steps:
            if (
                isinstance(s.params, Locate)
                and s.object is not None
                and s.params.measured_length_m is not None
            ):
                half = 0.5 * s.params.measured_length_m
                out[s.object] = max(out.get(s.object, 0.0), half)
        return out

    def final_poses(self) -> dict[int, FloatArray]:
        """Where every object's marker ends if every step succeeds (reference frame)."""
        return self.pose_history()[-1]

    def place_pose(self, step: Step, poses: dict[int, FloatArray]) -> FloatArray:
        """Where a ``place`` or ``stack`` leaves its object: upright, resting on the table
        (marker :data:`CUBE_SIZE_M` up) or on the object below (its marker height plus
        that), at the step's position and heading."""
        if isinstance(step.params, Stack):
            below = poses[step.params.onto]
            T = below @ step.params.target_in_onto
            z = float(below[2, 3]) + CUBE_SIZE_M
        elif isinstance(step.params, Place):
            T = step.params.target
            z = CUBE_SIZE_M
        else:
            raise ProgramError(f"a {step.skill} step sets nothing down.")
        return upright_pose(np.array([T[0, 3], T[1, 3], z]), float(yaw_from_matrix(T[:3, :3])))

    def pushed_pose(self, step: Step, poses: dict[int, FloatArray]) -> FloatArray:
        """Where a ``push`` leaves its object: slid and turned in its own frame."""
        if not isinstance(step.params, Push):
            raise ProgramError(f"a {step.skill} step pushes nothing.")
        T = poses[step.object]  # type: ignore[index]
        d = step.params.displacement_in_object
        R = T[:3, :3]
        p = T[:3, 3] + R[:, :2] @ d[:2]
        return transform_from_Rp(rot_z(np.radians(step.params.turn_deg)) @ R, p)

    def relocated(self, moves: dict[int, tuple[float, float, float]]) -> Program:
        """A copy with objects moved by (dx, dy [m], dyaw [deg]) before the task starts."""
        objects = {k: T.copy() for k, T in self.objects.items()}
        for marker, (dx, dy, dyaw) in moves.items():
            if marker not in objects:
                raise ProgramError(
                    f"cannot move object {marker}: the program has objects "
                    f"{', '.join(map(str, sorted(objects)))}."
                )
            T = objects[marker]
            objects[marker] = transform_from_Rp(
                rot_z(np.radians(dyaw)) @ T[:3, :3], T[:3, 3] + np.array([dx, dy, 0.0])
            )
        return Program(
            objects,
            list(self.steps),  # frozen: shared, not copied
            self.start_tcp.copy(),
            self.source,
            {**self.meta, "relocated": {str(k): list(v) for k, v in moves.items()}},
        )


def schema_text() -> str:
    """The JSON Schema of program files."""
    return resources.files("handlfd.skills").joinpath("program.schema.json").read_text()


#: Below this speed [m/s] an object counts as at rest (the object-velocity feature's threshold).
REST_SPEED_M_S = 0.01


def locate_length(rel: FloatArray) -> float | None:
    """How long [m] the object is along a locate glide, from the TCP path in its frame (n, 3).

    A glide near the table rises over the object and comes down behind it (skills.md): the
    hand stays at the top of its rise (within 1 cm) over a stretch about as long as the
    object plus the hand's small margins. None when the glide was not low on both
    sides of the object (a glide over its top at one height measures nothing).
    """
    finite = np.all(np.isfinite(rel), axis=1)
    rel = rel[finite]
    if rel.shape[0] < 5:
        return None
    near = np.linalg.norm(rel[:, :2], axis=1) < 0.15
    low = near & (rel[:, 2] < -0.02)
    horizontal = np.linalg.norm(rel[:, :2], axis=1)
    top = float(np.max(rel[horizontal < 0.08, 2], initial=-np.inf))
    if not top > -0.005:  # never over the object's top
        return None
    over = (rel[:, 2] > top - 0.01) & (horizontal < 0.08)
    i_over = np.flatnonzero(over)
    if i_over.size < 2:
        return None
    before = np.flatnonzero(low[: i_over[0]])
    after = np.flatnonzero(low[i_over[-1] :])
    if before.size == 0 or after.size == 0:
        return None
    d = rel[i_over[-1] + after[0], :2] - rel[before[-1], :2]
    if np.linalg.norm(d) < 0.02:
        return None
    along = rel[i_over, :2] @ (d / np.linalg.norm(d))
    return float(along.max() - along.min())


class _Demonstrated:
    """What a step's parameters are read from: the demonstration's objects and TCP, and
    its segments (for where else an object is handled)."""

    def __init__(self, demo: Demonstration, segs: list[Segment]) -> None:
        self.demo, self.t, self.segs = demo, demo.t, segs
        self.ids = [int(i) for i in demo.object_ids]
        self.rest_samples = max(3, int(round(0.3 * demo.rate_hz)))

    def obj_pose(self, k: int, i: int) -> FloatArray:
        return upright_pose_from_quat(self.demo.p_ref_obj[i, k], self.demo.q_ref_obj[i, k])

    def tcp(self, i: int) -> FloatArray:
        return transform_from_pq(self.demo.p_ref_tcp[i], self.demo.q_ref_tcp[i])

    def index(self, time: float, lo: int = 0) -> int:
        return int(np.clip(np.searchsorted(self.t, time), lo, self.t.size - 1))

    def still_runs(self, k: int) -> NDArray[np.int_]:
        """run[j]: how many of the samples j..j+0.3 s object ``k`` is still in."""
        n = self.rest_samples
        speed = np.nan_to_num(self.demo.obj_speed[:, k], nan=np.inf)
        still = speed < REST_SPEED_M_S
        run = np.convolve(still.astype(int), np.ones(n, int), mode="full")
        return run[n - 1 : n - 1 + still.size]

    def rest_index(self, k: int, i: int, until: int | None = None) -> int:
        """The first sample from ``i`` on (before ``until``) where object ``k`` has stayed
        still for 0.3 s; ``i`` if there is none."""
        later = np.flatnonzero(self.still_runs(k)[i:until] >= self.rest_samples)
        return i if later.size == 0 else int(i + later[0])

    def rest_before(self, k: int, i: int, since: int = 0) -> int:
        """The last sample up to ``i`` (from ``since`` on) that ends 0.3 s in which object
        ``k`` was still; ``i`` if there is none."""
        n, run = self.rest_samples, self.still_runs(k)
        starts = np.flatnonzero(run[since : max(since, i - n + 2)] >= n)
        return i if starts.size == 0 else int(since + starts[-1] + n - 1)

    def settled_pose(self, k: int, samples: NDArray[np.int_]) -> FloatArray:
        """Object ``k``'s pose over ``samples`` (ascending): the median position, the turn
        of the sample nearest to it (the last sample's pose where none is known)."""
        p = self.demo.p_ref_obj[samples, k]
        ok = np.flatnonzero(np.all(np.isfinite(p), axis=1))
        if ok.size == 0:
            return self.obj_pose(k, int(samples[-1]))
        median = np.median(p[ok], axis=0)
        i = int(samples[ok[np.argmin(np.linalg.norm(p[ok] - median, axis=1))]])
        T = self.obj_pose(k, i)
        T[:3, 3] = median
        return T

    def handled(self, k_obj: int | None, after: int, before: bool) -> int | None:
        """Sample index where the nearest other segment that moves object ``k_obj`` (pick
        up, push, place, stack) starts after segment ``after`` (or ends before it)."""
        segs = self.segs
        order = range(after + 1, len(segs)) if not before else range(after - 1, -1, -1)
        for j in order:
            if segs[j].object == k_obj and str(segs[j].skill) in (
                "pick_up",
                "push",
                "place",
                "stack",
            ):
                return self.index(segs[j].start if not before else segs[j].end)
        return None

    def set_down(self, obj: int, k: int, n_seg: int, b: int) -> tuple[str, Params]:
        """A place or a stack, whatever the segment was called: where the object comes to
        rest, not where the segment happens to end (a boundary put early by the segmenter
        must not turn into a set-down in mid-air), on whatever is right under it; where it
        is seen there (its first second seen before it is handled again: a rest filled over
        a lost marker copies the smoother's overshoot at its edge; harsh noise, 4 Hz, seed
        688101: a stacked cube put 3.9 cm off its base)."""
        r = self.rest_index(k, b)
        seen = r + np.flatnonzero(self.demo.obj_observed[r : self.handled(obj, n_seg, False), k])
        at = seen[: int(round(self.demo.rate_hz))] if seen.size else np.array([r])
        T_k = self.settled_pose(k, at)
        end = self.demo.p_ref_obj[r].copy()
        end[k] = T_k[:3, 3]
        below = [
            m
            for kk, m in enumerate(self.ids)
            if kk != k
            and np.linalg.norm(end[kk, :2] - end[k, :2]) < 0.045
            and end[k, 2] > end[kk, 2] + 0.03
        ]
        if not below:  # nothing under it: it rests on the table
            return "place", Place(T_k)
        top = max(below, key=lambda m: float(end[self.ids.index(m), 2]))  # right under it
        return "stack", Stack(top, invert_transform(self.obj_pose(self.ids.index(top), r)) @ T_k)

    def push(self, obj: int, k: int, n_seg: int, a: int, b: int) -> Push:
        """From where the object rested before to where it comes to rest after, not where
        the segment happens to start and end: a boundary put early or late by the segmenter
        must not shorten the push (the cube still slides under the hand). Each the median
        over up to 1 s of rest (a noisy track spikes as the hand lets go)."""
        prev, nxt = self.handled(obj, n_seg, before=True), self.handled(obj, n_seg, before=False)
        a0, b0 = self.rest_before(k, a, since=prev or 0), self.rest_index(k, b, until=nxt)
        window = int(round(self.demo.rate_hz))
        last = min(b0 + window, self.t.size - 1 if nxt is None else nxt)
        T0 = self.settled_pose(k, np.arange(max(a0 - window, prev or 0), a0 + 1))
        T1 = self.settled_pose(k, np.arange(b0, last + 1))
        turn = (yaw_from_matrix(T1[:3, :3]) - yaw_from_matrix(T0[:3, :3]) + np.pi) % (
            2 * np.pi
        ) - np.pi
        return Push((T0[:3, :3].T @ (T1[:3, 3] - T0[:3, 3]))[:2], round(float(np.degrees(turn)), 3))

    def locate(self, k: int, a: int, b: int) -> Locate:
        """The glide in the object's frame, and the object's length along it if measured."""
        idx = np.linspace(a, b, min(25, b - a + 1)).round().astype(int)
        T_obj = self.obj_pose(k, a)
        path = np.stack([invert_transform(T_obj) @ self.tcp(i) for i in idx])
        inv = invert_transform(T_obj)
        rel = np.einsum("ij,nj->ni", inv[:3, :3], self.demo.p_ref_tcp[a : b + 1]) + inv[:3, 3]
        length = locate_length(rel)
        return Locate(path, None if length is None else round(length, 4))

    def step(self, n_seg: int, seg: Segment) -> Step:
        """The step of segment ``n_seg``, its parameters read from the demonstration (one
        sentence naming the segment when they cannot be: the hand or its object lost)."""
        try:
            return self._step(n_seg, seg)
        except ProgramError as exc:
            raise ProgramError(
                f"segment {n_seg + 1} ({seg.skill}, {seg.start:.2f}-{seg.end:.2f} s): {exc} "
                "The hand or its object is not tracked where the segment ends; move the cut "
                "(edit segments.json) or record that part again."
            ) from None

    def _step(self, n_seg: int, seg: Segment) -> Step:
        a = self.index(seg.start)
        b = self.index(seg.end, lo=a + 1)
        skill = str(seg.skill)
        obj = None if seg.object is None else int(seg.object)
        k = self.ids.index(obj) if obj in self.ids else None
        params: Params = NoParams()
        if k is None or obj is None:
            if skill in ("move_with", "move_to"):
                params = Rise(round(float(self.demo.p_ref_tcp[b, 2]), 4))
        elif skill == "pick_up":
            params = PickUp(invert_transform(self.obj_pose(k, b)) @ self.tcp(b))
        elif skill in ("move_with", "move_to"):
            params = Rise(round(float(self.demo.p_ref_tcp[b, 2]), 4))
        elif skill in ("place", "stack"):
            skill, params = self.set_down(obj, k, n_seg, b)
        elif skill == "push":
            params = self.push(obj, k, n_seg, a, b)
        elif skill == "locate":
            params = self.locate(k, a, b)
        return Step(skill, obj, params, float(seg.end - seg.start))


def program_from_demonstration(demo: Demonstration, labels: Labels, *, source: str = "") -> Program:
    """The task program of a processed demonstration and its segments (none marked unknown:
    a motion no skill explains is no step until the user says which skill it is)."""
    unknown = unknown_spans(labels)
    if unknown:
        raise HandlfdError(
            f"{'; '.join(unknown_sentence(s) for s in unknown)}: no skill explains "
            f"{'it' if len(unknown) == 1 else 'them'} (marked unknown in the segments); "
            'relabel: give the segment its skill and delete its "unknown" in segments.json '
            "(or relabel it in handlfd ui), then make the program from those segments."
        )
    if not len(demo.object_ids):
        raise HandlfdError(
            "the demonstration has no objects (a hand-only recording): a robot program needs "
            "at least one object with a marker in view; the segments still show its skills."
        )
    read = _Demonstrated(demo, list(labels))
    objects = {
        m: read.obj_pose(k, 0)
        for k, m in enumerate(read.ids)
        if np.all(np.isfinite(demo.p_ref_obj[0, k]))
    }
    steps = [read.step(n, seg) for n, seg in enumerate(read.segs)]
    program = Program(objects, steps, read.tcp(0), source, {"from": "demonstration"})
    program.check()
    return program


def with_motions(program: Program, motions: list[StepMotion | None]) -> Program:
    """The program with each step's learned motion (None: the step keeps none)."""
    if len(motions) != len(program.steps):
        raise ProgramError(f"{len(motions)} motions for {len(program.steps)} steps.")
    steps = [replace(s, motion=m) for s, m in zip(program.steps, motions, strict=True)]
    return replace(program, steps=steps)
