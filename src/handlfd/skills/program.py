"""The task program: a demonstration as an editable list of skill instances.

Each step names its skill and object and keeps its parameters in the frame
that makes them reusable (thesis 3.9):

- ``pick_up``: the grasp, the TCP pose in the object's frame (o_T_h, eq. 3.6);
- ``move_with`` / ``move_to``: the height [m] the TCP rises to;
- ``place``: the target pose of the object in the reference frame;
- ``stack``: the target pose of the object in the frame of the object below;
- ``push``: the displacement [m] and turn [deg] of the object in its own frame;
- ``locate``: the TCP path in the object's frame, and where the glide measured it, the
  object's length along the glide (``measured_length_m``; obstacles get that size);
- every step, optionally: ``motion``, the demonstrated motion of its segment as a
  Cartesian DMP (written by ``handlfd program``; ``handlfd.generalization.dmp``), which
  the robot runs from where it is to the goal the executor sets.

Objects are listed with their initial pose (marker position, heading). Moving
an object (relocation) changes only its initial pose: every parameter in its
frame follows, a place target in the reference frame stays put.

JSON schema: ``program.schema.json`` beside this file (``handlfd.program/1``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from handlfd.errors import HandlfdError
from handlfd.geometry import (
    invert_transform,
    pq_from_transform,
    rot_z,
    transform_from_pq,
    transform_from_Rp,
    yaw_from_matrix,
)
from handlfd.skills.config import SkillConfig, default_skill_config

FloatArray = NDArray[np.float64]
SCHEMA = "handlfd.program/1"


#: Parameters every step of a skill needs.
REQUIRED_PARAMS: dict[str, tuple[str, ...]] = {
    "pick_up": ("grasp",),
    "place": ("target",),
    "stack": ("onto", "target_in_onto"),
    "push": ("displacement_in_object", "turn_deg"),
    "locate": ("path_in_object",),
    "move_with": ("rise_to_z_m",),
    "move_to": ("rise_to_z_m",),
}


class ProgramError(HandlfdError):
    """A task program is malformed or cannot be executed."""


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


def _pose_json(T: FloatArray) -> dict[str, Any]:
    p, q = pq_from_transform(T)
    return {"position": np.round(p, 6).tolist(), "quaternion": np.round(q, 8).tolist()}


def _pose_from_json(data: Any, where: str) -> FloatArray:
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


@dataclass
class Step:
    """One skill instance; ``params`` as documented in the module docstring."""

    skill: str
    object: int | None
    params: dict[str, Any] = field(default_factory=dict)
    duration_s: float = 0.0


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
        steps = []
        for s in self.steps:
            item: dict[str, Any] = {"skill": s.skill, "object": s.object}
            for k, v in s.params.items():
                if isinstance(v, np.ndarray) and v.shape == (4, 4):
                    item[k] = _pose_json(v)
                elif isinstance(v, np.ndarray) and v.ndim == 3:
                    item[k] = [_pose_json(T) for T in v]
                elif isinstance(v, np.ndarray):
                    item[k] = np.round(v, 6).tolist()
                else:
                    item[k] = v
            item["duration_s"] = round(float(s.duration_s), 3)
            steps.append(item)
        return {
            "schema": SCHEMA,
            "source": self.source,
            "start_tcp": _pose_json(self.start_tcp),
            "objects": objects,
            "steps": steps,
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
            params: dict[str, Any] = {}
            for k, v in item.items():
                if k in ("skill", "object", "duration_s"):
                    continue
                if isinstance(v, dict) and "quaternion" in v:
                    params[k] = _pose_from_json(v, f"{where} {k}")
                elif isinstance(v, list) and v and isinstance(v[0], dict):
                    params[k] = np.stack([_pose_from_json(x, f"{where} {k}") for x in v])
                elif isinstance(v, list):
                    params[k] = np.asarray(v, dtype=np.float64)
                else:
                    params[k] = v
            steps.append(
                Step(
                    skill,
                    None if obj is None else int(obj),
                    params,
                    float(item.get("duration_s", 0.0)),
                )
            )
        program = cls(
            objects,
            steps,
            _pose_from_json(data.get("start_tcp"), f"{source} start_tcp"),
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
            for key in REQUIRED_PARAMS.get(s.skill, ()):
                if key not in s.params:
                    raise ProgramError(f"{where} lacks its parameter {key!r}.")
            if (
                s.skill in ("pick_up", "push", "locate", "place", "stack", "move_with")
                and s.object is None
            ):
                raise ProgramError(f"{where} needs an object.")
            if s.skill == "pick_up":
                held = s.object
            elif s.skill in ("move_with", "place", "stack") and s.object != held:
                raise ProgramError(f"{where} acts on object {s.object} but the hand holds {held}.")
            if s.skill == "stack" and int(s.params["onto"]) not in self.objects:
                raise ProgramError(
                    f"{where} stacks onto object {s.params['onto']}, which is not listed."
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
                if s.skill == "stack":
                    on_top[s.object] = int(s.params["onto"])  # type: ignore[index]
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
            if s.skill == "locate" and s.object is not None and "measured_length_m" in s.params:
                half = 0.5 * float(s.params["measured_length_m"])
                out[s.object] = max(out.get(s.object, 0.0), half)
        return out

    def final_poses(self) -> dict[int, FloatArray]:
        """Where every object's marker ends if every step succeeds (reference frame)."""
        return self.pose_history()[-1]

    def place_pose(self, step: Step, poses: dict[int, FloatArray]) -> FloatArray:
        """Where a ``place`` or ``stack`` leaves its object: upright, resting on the table
        (marker :data:`CUBE_SIZE_M` up) or on the object below (its marker height plus
        that), at the step's position and heading."""
        if step.skill == "stack":
            below = poses[int(step.params["onto"])]
            T = below @ step.params["target_in_onto"]
            z = float(below[2, 3]) + CUBE_SIZE_M
        else:
            T = step.params["target"]
            z = CUBE_SIZE_M
        return upright_pose(np.array([T[0, 3], T[1, 3], z]), float(yaw_from_matrix(T[:3, :3])))

    def pushed_pose(self, step: Step, poses: dict[int, FloatArray]) -> FloatArray:
        T = poses[step.object]  # type: ignore[index]
        d = np.asarray(step.params["displacement_in_object"], dtype=np.float64)
        R = T[:3, :3]
        p = T[:3, 3] + R[:, :2] @ d[:2]
        return transform_from_Rp(rot_z(np.radians(float(step.params["turn_deg"]))) @ R, p)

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
            [Step(s.skill, s.object, dict(s.params), s.duration_s) for s in self.steps],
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


def program_from_demonstration(demo: Any, labels: Any, *, source: str = "") -> Program:
    """The task program of a processed demonstration and its segments."""
    t = demo.t
    ids = [int(i) for i in demo.object_ids]
    if not ids:
        raise HandlfdError(
            "the demonstration has no objects (a hand-only recording): a robot program needs "
            "at least one object with a marker in view; the segments still show its skills."
        )

    def obj_pose(k: int, i: int) -> FloatArray:
        return upright_pose_from_quat(demo.p_ref_obj[i, k], demo.q_ref_obj[i, k])

    def tcp(i: int) -> FloatArray:
        return transform_from_pq(demo.p_ref_tcp[i], demo.q_ref_tcp[i])

    rest_samples = max(3, int(round(0.3 * demo.rate_hz)))

    def still_runs(k: int) -> NDArray[np.int_]:
        """run[j]: how many of the samples j..j+0.3 s object ``k`` is still in."""
        speed = np.nan_to_num(demo.obj_speed[:, k], nan=np.inf)
        still = speed < REST_SPEED_M_S
        run = np.convolve(still.astype(int), np.ones(rest_samples, int), mode="full")
        return run[rest_samples - 1 : rest_samples - 1 + still.size]

    def rest_index(k: int, i: int, until: int | None = None) -> int:
        """The first sample from ``i`` on (before ``until``) where object ``k`` has stayed
        still for 0.3 s; ``i`` if there is none."""
        later = np.flatnonzero(still_runs(k)[i:until] >= rest_samples)
        return i if later.size == 0 else int(i + later[0])

    def rest_before(k: int, i: int, since: int = 0) -> int:
        """The last sample up to ``i`` (from ``since`` on) that ends 0.3 s in which object
        ``k`` was still; ``i`` if there is none."""
        run = still_runs(k)
        starts = np.flatnonzero(run[since : max(since, i - rest_samples + 2)] >= rest_samples)
        return i if starts.size == 0 else int(since + starts[-1] + rest_samples - 1)

    def settled_pose(k: int, lo: int, hi: int) -> FloatArray:
        """Object ``k``'s pose over samples ``lo..hi``: the median position, the turn of the
        sample nearest to it."""
        p = demo.p_ref_obj[lo : hi + 1, k]
        ok = np.flatnonzero(np.all(np.isfinite(p), axis=1))
        if ok.size == 0:
            return obj_pose(k, hi)
        median = np.median(p[ok], axis=0)
        i = lo + int(ok[np.argmin(np.linalg.norm(p[ok] - median, axis=1))])
        T = obj_pose(k, i)
        T[:3, 3] = median
        return T

    def handled(k_obj: int | None, after: int, before: bool) -> int | None:
        """Sample index where the nearest other segment that moves object ``k_obj`` (pick
        up, push, place, stack) starts after segment ``after`` (or ends before it)."""
        order = range(after + 1, len(segs)) if not before else range(after - 1, -1, -1)
        for j in order:
            if segs[j].object == k_obj and str(segs[j].skill) in (
                "pick_up",
                "push",
                "place",
                "stack",
            ):
                edge = segs[j].start if not before else segs[j].end
                return int(np.clip(np.searchsorted(t, edge), 0, t.size - 1))
        return None

    objects = {
        m: obj_pose(k, 0) for k, m in enumerate(ids) if np.all(np.isfinite(demo.p_ref_obj[0, k]))
    }
    steps: list[Step] = []
    grasp: dict[int, FloatArray] = {}
    segs = list(labels)
    for n_seg, seg in enumerate(segs):
        a = int(np.clip(np.searchsorted(t, seg.start), 0, t.size - 1))
        b = int(np.clip(np.searchsorted(t, seg.end), a + 1, t.size - 1))
        skill = str(seg.skill)
        obj = None if seg.object is None else int(seg.object)
        k = ids.index(obj) if obj in ids else None
        params: dict[str, Any] = {}
        if skill == "pick_up" and k is not None:
            params["grasp"] = invert_transform(obj_pose(k, b)) @ tcp(b)
            grasp[obj] = params["grasp"]  # type: ignore[index]
        elif skill in ("move_with", "move_to"):
            params["rise_to_z_m"] = round(float(demo.p_ref_tcp[b, 2]), 4)
        elif skill in ("place", "stack") and k is not None:
            # Where the object comes to rest, not where the segment happens to end: a boundary
            # put early by the segmenter must not turn into a set-down in mid-air.
            r = rest_index(k, b)
            end = demo.p_ref_obj[r]
            below = [
                m
                for kk, m in enumerate(ids)
                if kk != k
                and np.linalg.norm(end[kk, :2] - end[k, :2]) < 0.045
                and end[k, 2] > end[kk, 2] + 0.03
            ]
            if not below:  # nothing under it: it rests on the table
                skill, params["target"] = "place", obj_pose(k, r)
            else:  # it rests on another object: a stack, whatever the segment was called
                top = max(below, key=lambda m: float(end[ids.index(m), 2]))  # right under it
                skill, u = "stack", ids.index(top)
                params["onto"] = top
                params["target_in_onto"] = invert_transform(obj_pose(u, r)) @ obj_pose(k, r)
        elif skill == "push" and k is not None:
            # From where the object rested before to where it comes to rest after, not where
            # the segment happens to start and end: a boundary put early or late by the
            # segmenter must not shorten the push (the cube still slides under the hand).
            # Each the median over up to 1 s of rest (a noisy track spikes as the hand
            # lets go).
            prev, nxt = handled(obj, n_seg, before=True), handled(obj, n_seg, before=False)
            a0, b0 = rest_before(k, a, since=prev or 0), rest_index(k, b, until=nxt)
            window = int(round(demo.rate_hz))
            T0 = settled_pose(k, max(a0 - window, prev or 0), a0)
            T1 = settled_pose(k, b0, min(b0 + window, t.size - 1 if nxt is None else nxt))
            params["displacement_in_object"] = (T0[:3, :3].T @ (T1[:3, 3] - T0[:3, 3]))[:2]
            params["turn_deg"] = round(
                float(
                    np.degrees(
                        (yaw_from_matrix(T1[:3, :3]) - yaw_from_matrix(T0[:3, :3]) + np.pi)
                        % (2 * np.pi)
                        - np.pi
                    )
                ),
                3,
            )
        elif skill == "locate" and k is not None:
            idx = np.linspace(a, b, min(25, b - a + 1)).round().astype(int)
            T_obj = obj_pose(k, a)
            params["path_in_object"] = np.stack([invert_transform(T_obj) @ tcp(i) for i in idx])
            inv = invert_transform(T_obj)
            rel = np.einsum("ij,nj->ni", inv[:3, :3], demo.p_ref_tcp[a : b + 1]) + inv[:3, 3]
            length = locate_length(rel)
            if length is not None:
                params["measured_length_m"] = round(length, 4)
        steps.append(Step(skill, obj, params, float(seg.end - seg.start)))
    program = Program(objects, steps, tcp(0), source, {"from": "demonstration"})
    program.check()
    return program
