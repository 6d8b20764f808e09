"""The scripted human demonstrator: skills as hand motions with true segment boundaries.

The world is the reference frame of marker 0: x, y on the table, z up,
the table surface at z = 0. Objects are 6 cm cubes with their 5 cm marker
on the top face; an object's pose *is* its marker pose (origin at the top
face centre, z up when the cube stands on the table).

Each skill method schedules hand strokes on the timeline and returns the
:class:`~handlfd.recording.Segment` it produced, with its boundaries placed
by the rules of ``shared/spec/skills.md``:

- ``pick_up`` ends when the fingers have closed on the object;
- ``move_with`` / ``move_to`` end when the rise ends;
- ``place`` / ``stack`` end when the fingers have opened over the set-down object;
- ``push`` ends when the object has stopped and the hand has left it;
- ``locate`` ends when the glide ends.

A human, not a robot: minimum-jerk strokes that blend (the next travel
starts while the hand still rises), pauses, a per-recording speed factor and
per-skill variation of speed, heights, approach directions and grasp yaw.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from handlfd.geometry import (
    invert_transform,
    rot_z,
    rotation_from_zy,
    transform_from_Rp,
    wrap_quarter_turn,
    yaw_from_matrix,
)
from handlfd.recording.labels import Segment
from handlfd.synth.timeline import ObjectTrack, PositionTrack, RotationTrack, ScalarTrack

FloatArray = NDArray[np.float64]

CUBE_SIZE_M = 0.06
MARKER_SIZE_M = 0.05
#: Table region where objects stand and are put down [m], reference frame.
WORKSPACE_X = (0.08, 0.46)
WORKSPACE_Y = (-0.22, 0.22)
#: Objects keep this far from marker 0 (it lies on the table at the origin) [m].
REFERENCE_CLEARANCE_M = 0.08
#: Centre distance two cubes on the table keep at least [m].
MIN_SEPARATION_M = 0.10
MAX_HAND_HEIGHT_M = 0.36

_DOWN = np.diag([1.0, -1.0, -1.0])  # TCP z pointing down, fingers opening along -y_world


def _wrap(angle: float) -> float:
    return float((angle + np.pi) % (2 * np.pi) - np.pi)


def _small_tilt(rng: np.random.Generator, sigma_deg: float) -> FloatArray:
    from scipy.spatial.transform import Rotation

    rv = np.array([rng.normal(0, sigma_deg), rng.normal(0, sigma_deg), 0.0]) * np.pi / 180
    return Rotation.from_rotvec(rv).as_matrix()


def flat_pose(xy: FloatArray, z: float, yaw: float) -> FloatArray:
    """Pose of a marker lying flat (z up) at ``(x, y, z)`` with heading ``yaw``."""
    return transform_from_Rp(rot_z(yaw), np.array([xy[0], xy[1], z]))


@dataclass
class Style:
    """How this demonstrator moves (drawn once per recording)."""

    speed: float  # overall speed factor (0.5 slow .. 1.5 fast)
    open_aperture: float  # fingers open [m]
    hold_aperture: float  # fingers on a 6 cm cube [m]
    closed_aperture: float  # fingers closed on nothing [m]
    comfort_yaw: float  # preferred heading of the TCP x axis [rad]
    variation: float = 0.15  # per-skill speed variation (relative)


@dataclass
class Demonstrator:
    """Builds the continuous-time demonstration skill by skill."""

    rng: np.random.Generator
    style: Style
    objects: dict[int, FloatArray]  # planned current pose of every object (4x4)
    start_position: FloatArray
    start_rotation: FloatArray
    start_aperture: float
    position: PositionTrack = field(init=False)
    rotation: RotationTrack = field(init=False)
    aperture: ScalarTrack = field(init=False)
    tracks: dict[int, ObjectTrack] = field(init=False)
    segments: list[Segment] = field(init=False, default_factory=list)
    now: float = 0.0  # the current segment boundary [s]
    xy_free_at: float = 0.0  # when the next horizontal travel may start [s]
    held: int | None = None
    on_top: dict[int, int] = field(default_factory=dict)  # upper -> lower
    held_intervals: list[tuple[int, float, float]] = field(default_factory=list)
    _T_tcp_held: FloatArray | None = None
    _held_since: float = 0.0

    def __post_init__(self) -> None:
        self.position = PositionTrack(np.asarray(self.start_position, dtype=np.float64))
        self.rotation = RotationTrack(np.asarray(self.start_rotation, dtype=np.float64))
        self.aperture = ScalarTrack(np.asarray(self.start_aperture, dtype=np.float64))
        self.tracks = {i: ObjectTrack(T.copy()) for i, T in self.objects.items()}
        self.segments = []

    # -- helpers -------------------------------------------------------------
    def _v(self) -> float:
        """Speed of this skill: the demonstrator's speed with per-skill variation."""
        s = self.style
        return s.speed * float(self.rng.uniform(1 - s.variation, 1 + s.variation))

    def _p(self) -> FloatArray:
        return self.position.final()

    def _R(self) -> FloatArray:
        return self.rotation.final()

    def _a(self) -> float:
        return float(self.aperture.final())

    def _turn(self, t0: float, t1: float, R: FloatArray) -> None:
        t0 = max(t0, self.rotation.free_at())
        self.rotation.add(t0, max(t1, t0 + 0.2), R)

    def _set_aperture(self, t0: float, t1: float, a: float) -> float:
        t0 = max(t0, self.aperture.free_at())
        t1 = max(t1, t0 + 0.15)
        self.aperture.add(t0, t1, np.asarray(a))
        return t1

    def _stroke(self, t0: float, t1: float, delta: FloatArray) -> None:
        delta = np.asarray(delta, dtype=np.float64)
        if np.linalg.norm(delta) > 1e-9:
            self.position.add(t0, t1, delta)

    def _travel_time(
        self, distance: float, v: float, base: float = 0.55, speed: float = 0.32
    ) -> float:
        return (base + distance / speed) / v

    def _end(self, skill: str, obj: int | None, start: float, end: float) -> Segment:
        seg = Segment(skill, obj, start, end)
        self.segments.append(seg)
        self.now = end
        return seg

    def _free_spot(
        self, exclude: set[int], near: FloatArray | None = None, min_travel: float = 0.08
    ) -> FloatArray:
        """A table position at least MIN_SEPARATION_M from every other object."""
        others = [T[:2, 3] for i, T in self.objects.items() if i not in exclude]
        for _ in range(400):
            xy = np.array([self.rng.uniform(*WORKSPACE_X), self.rng.uniform(*WORKSPACE_Y)])
            if np.linalg.norm(xy) < REFERENCE_CLEARANCE_M:
                continue
            if any(np.linalg.norm(xy - o) < MIN_SEPARATION_M for o in others):
                continue
            if near is not None and np.linalg.norm(xy - near[:2]) < min_travel:
                continue
            return xy
        raise RuntimeError("no free spot on the table for the demonstration")

    def _stack_top(self, obj: int) -> int:
        """The object at the top of the stack that ``obj`` is part of."""
        top = obj
        changed = True
        while changed:
            changed = False
            for upper, lower in self.on_top.items():
                if lower == top:
                    top, changed = upper, True
        return top

    def _carried_with(self, obj: int) -> list[int]:
        """``obj`` and everything standing on it."""
        out = [obj]
        for upper, lower in self.on_top.items():
            if lower == obj:
                out += self._carried_with(upper)
        return out

    def _approach_heights(self, z_target: float) -> float:
        """The target height, lowered if needed so that an approach never rises."""
        return min(z_target, float(self._p()[2]))

    def _approach(
        self, target: FloatArray, v: float, *, pre_height: float, final_descent_speed: float = 0.12
    ) -> float:
        """Travel to ``target`` (x, y, z) blending horizontal travel and descent.

        The height never increases. Returns when the hand arrives [s].
        """
        p = self._p()
        z_goal = self._approach_heights(float(target[2]))
        z_pre = min(max(pre_height, z_goal), float(p[2]))
        dxy = np.array([target[0] - p[0], target[1] - p[1], 0.0])
        T_h = self._travel_time(float(np.linalg.norm(dxy)), v)
        t_h0 = self.xy_free_at  # during the previous rise, or at its end
        t_h1 = max(t_h0 + T_h, self.now + 0.45 / v)
        self._stroke(t_h0, t_h1, dxy)
        # First descent during the travel, to the pre-approach height.
        if z_pre < p[2]:
            d0 = max(self.now, t_h0 + self.rng.uniform(0.15, 0.5) * (t_h1 - t_h0))
            self._stroke(d0, max(t_h1, d0 + 0.3 / v), np.array([0, 0, z_pre - p[2]]))
        # Final descent, mostly vertical, finishing after the travel.
        arrive = t_h1
        if z_goal < z_pre:
            d0 = max(self.now, t_h1 - self.rng.uniform(0.0, 0.25) * (t_h1 - t_h0))
            dur = (0.25 + (z_pre - z_goal) / final_descent_speed) / v
            arrive = d0 + dur
            self._stroke(d0, arrive, np.array([0, 0, z_goal - z_pre]))
        return max(arrive, t_h1)

    # -- skills --------------------------------------------------------------
    def _reach_and_close(self, T_o: FloatArray, start: float, v: float) -> float:
        """Approach the cube at ``T_o`` with opening fingers, pause, close them on it.

        Returns when the fingers have closed [s].
        """
        yaw_o = float(yaw_from_matrix(T_o[:3, :3]))
        # The grasp heading: the face-aligned heading nearest to the comfortable one.
        pref = self.style.comfort_yaw + self.rng.normal(0, np.deg2rad(15))
        yaw = yaw_o + wrap_quarter_turn(pref - yaw_o) + self.rng.normal(0, np.deg2rad(4))
        R_g = rot_z(yaw) @ _DOWN @ _small_tilt(self.rng, 3.0)
        depth = self.rng.uniform(0.018, 0.03)
        p_g = T_o[:3, 3] + np.array([*self.rng.normal(0, 0.003, 2), -depth])
        # Open the fingers early in the approach.
        a_open = self.style.open_aperture * self.rng.uniform(0.92, 1.0)
        self._set_aperture(start, start + 0.5 / v, a_open)
        t_rot0 = max(self.now, self.xy_free_at)
        arrive = self._approach(p_g, v, pre_height=p_g[2] + self.rng.uniform(0.03, 0.09))
        self._turn(t_rot0, arrive - 0.2 / v, R_g)
        # Pause near the object, then close the fingers slowly on it.
        t_close0 = arrive + self.rng.uniform(0.15, 0.7) / v
        return self._set_aperture(
            t_close0, t_close0 + self.rng.uniform(0.35, 0.8) / v, self.style.hold_aperture
        )

    def pick_up(self, obj: int) -> Segment:
        if self.held is not None:
            raise ValueError(f"pick_up({obj}) while holding {self.held}")
        start, v = self.now, self._v()
        T_o = self.objects[obj]
        t_close1 = self._reach_and_close(T_o, start, v)
        T_ref_tcp = transform_from_Rp(self._R(), self._p())
        self._T_tcp_held = invert_transform(T_ref_tcp) @ T_o
        for o in self._carried_with(obj):
            T_tcp_o = invert_transform(T_ref_tcp) @ self.objects[o]
            self.tracks[o].held(t_close1, T_tcp_o)
        self.on_top.pop(obj, None)
        self.held = obj
        self._held_since = t_close1
        self.xy_free_at = t_close1
        return self._end("pick_up", obj, start, t_close1)

    def _rise(self, skill: str, obj: int | None, at_least: float = 0.0) -> Segment:
        start, v = self.now, self._v()
        p = self._p()
        z_top = min(float(p[2]) + self.rng.uniform(0.07, 0.18), MAX_HAND_HEIGHT_M)
        z_top = max(z_top, float(p[2]) + 0.05, at_least)
        dz = z_top - float(p[2])
        drift = self.rng.normal(0, 0.015, 2)
        t0 = start + self.rng.uniform(0.0, 0.25) / v
        t1 = t0 + (0.45 + dz / 0.22) / v
        self._stroke(t0, t1, np.array([drift[0], drift[1], dz]))
        # The next travel may start while the hand still rises.
        self.xy_free_at = t1 - self.rng.uniform(0.0, 0.45) * (t1 - t0)
        return self._end(skill, obj, start, t1)

    def move_with(self, obj: int | None = None) -> Segment:
        if self.held is None or (obj is not None and obj != self.held):
            raise ValueError("move_with needs the object held")
        # High enough to carry the cube over the tallest other object (its bottom 1 cm above
        # that top): a cube set onto a stack of two needs it.
        carried = self._carried_with(self.held)
        tops = [float(T[2, 3]) for i, T in self.objects.items() if i not in carried]
        marker_above_tcp = float(self.objects[self.held][2, 3] - self._p()[2])
        bottom_below_tcp = CUBE_SIZE_M - marker_above_tcp
        at_least = max(tops, default=0.0) + 0.01 + bottom_below_tcp
        return self._rise("move_with", self.held, at_least=at_least)

    def move_to(self, obj: int | None = None) -> Segment:
        if self.held is not None:
            raise ValueError("move_to with an object held")
        if obj is None and self.segments:
            obj = self.segments[-1].object
        return self._rise("move_to", obj)

    def _release(self, skill: str, T_o_target: FloatArray, onto: int | None) -> Segment:
        obj = self.held
        assert obj is not None and self._T_tcp_held is not None
        start, v = self.now, self._v()
        T_tcp_target = T_o_target @ invert_transform(self._T_tcp_held)
        t_rot0 = max(self.now, self.xy_free_at)
        arrive = self._approach(
            T_tcp_target[:3, 3],
            v,
            pre_height=T_tcp_target[2, 3] + self.rng.uniform(0.02, 0.06),
            final_descent_speed=0.09,
        )
        self._turn(t_rot0, arrive - 0.15 / v, T_tcp_target[:3, :3])
        # The object rests from the moment the hand has set it down.
        carried = [
            o
            for o in self.tracks
            if self.tracks[o].pieces and self.tracks[o].pieces[-1][0] == "held"
        ]
        T_ref_tcp = transform_from_Rp(self._R(), self._p())
        for o in carried:
            T_new = self.tracks[o](np.array([arrive]), T_ref_tcp[None])[0]
            self.tracks[o].rest(arrive, T_new)
            self.objects[o] = T_new
        t_open0 = arrive + self.rng.uniform(0.1, 0.4) / v
        t_open1 = self._set_aperture(
            t_open0,
            t_open0 + self.rng.uniform(0.3, 0.7) / v,
            self.style.open_aperture * self.rng.uniform(0.8, 1.0),
        )
        if onto is not None:
            self.on_top[obj] = onto
        self.held_intervals.append((obj, self._held_since, t_open1))
        self.held = None
        self._T_tcp_held = None
        self.xy_free_at = t_open1
        return self._end(skill, obj, start, t_open1)

    def place(self, obj: int | None = None) -> Segment:
        if self.held is None or (obj is not None and obj != self.held):
            raise ValueError("place needs the object held")
        obj = self.held
        T_o = self.objects[obj]
        xy = self._free_spot({obj, *self._carried_with(obj)}, near=T_o[:3, 3])
        yaw = float(yaw_from_matrix(T_o[:3, :3])) + self.rng.uniform(-0.6, 0.6)
        return self._release("place", flat_pose(xy, CUBE_SIZE_M, yaw), None)

    def stack(self, obj: int | None, onto: int) -> Segment:
        if self.held is None or (obj is not None and obj != self.held):
            raise ValueError("stack needs the object held")
        obj = self.held
        onto = self._stack_top(onto)
        if onto == obj:
            raise ValueError("cannot stack an object on itself")
        T_u = self.objects[onto]
        T_o = self.objects[obj]
        yaw_u = float(yaw_from_matrix(T_u[:3, :3]))
        yaw_o = float(yaw_from_matrix(T_o[:3, :3]))
        yaw = yaw_o + wrap_quarter_turn(yaw_u - yaw_o) + self.rng.normal(0, np.deg2rad(5))
        xy = T_u[:2, 3] + self.rng.normal(0, 0.004, 2)
        return self._release("stack", flat_pose(xy, T_u[2, 3] + CUBE_SIZE_M, yaw), onto)

    def _close_fingers(self, v: float) -> None:
        a = self.style.closed_aperture * self.rng.uniform(0.9, 1.1)
        self._set_aperture(self.now, self.now + 0.6 / v, a)

    def push(self, obj: int) -> Segment:
        if self.held is not None:
            raise ValueError("push while holding an object")
        start, v = self.now, self._v()
        base = obj
        while base in self.on_top:  # a stack is pushed at its bottom cube and glides whole
            base = self.on_top[base]
        T_o = self.objects[base]
        moving = self._carried_with(base)
        xy0 = T_o[:2, 3]
        others = [T[:2, 3] for i, T in self.objects.items() if i not in moving]
        for _ in range(400):
            ang = self.rng.uniform(-np.pi, np.pi)
            d = np.array([np.cos(ang), np.sin(ang)])
            dist = self.rng.uniform(0.05, 0.12)
            xy1 = xy0 + dist * d
            inside = (
                WORKSPACE_X[0] <= xy1[0] <= WORKSPACE_X[1]
                and WORKSPACE_Y[0] <= xy1[1] <= WORKSPACE_Y[1]
                and np.linalg.norm(xy1) >= REFERENCE_CLEARANCE_M
            )
            # Keep the hand's start behind the cube clear of other cubes as well.
            behind = xy0 - d * 0.1
            if (
                inside
                and all(np.linalg.norm(xy1 - o) >= MIN_SEPARATION_M for o in others)
                and all(np.linalg.norm(behind - o) >= 0.07 for o in others)
            ):
                break
        else:
            raise RuntimeError("no free direction to push the object")
        d3 = np.array([d[0], d[1], 0.0])
        h = self.rng.uniform(0.02, 0.035)
        contact = np.array([*(xy0 - d * (CUBE_SIZE_M / 2 + 0.008)), h])
        pre = contact - d3 * self.rng.uniform(0.04, 0.08)
        tilt = np.deg2rad(self.rng.uniform(15, 35))
        z_axis = np.array([0, 0, -np.cos(tilt)]) + d3 * np.sin(tilt)
        R_push = rotation_from_zy(z_axis, np.cross([0.0, 0.0, 1.0], d3))
        self._close_fingers(v)
        t_rot0 = max(self.now, self.xy_free_at)
        arrive = self._approach(pre, v, pre_height=h + self.rng.uniform(0.03, 0.08))
        self._turn(t_rot0, arrive - 0.1 / v, R_push)
        # Lateral approach near table height, then the push itself.
        p = self._p()
        t_a0 = arrive + self.rng.uniform(0.0, 0.2) / v
        t_a1 = t_a0 + self.rng.uniform(0.4, 0.8) / v
        self._stroke(t_a0, t_a1, np.array([contact[0] - p[0], contact[1] - p[1], 0.0]))
        t_p0 = t_a1 + self.rng.uniform(0.05, 0.25) / v
        t_p1 = t_p0 + (0.6 + dist / 0.10) / v
        self._stroke(t_p0, t_p1, d3 * dist)
        dyaw = self.rng.uniform(-0.2, 0.2)
        for o in moving:
            T_start = self.objects[o]
            self.tracks[o].glide(t_p0, t_p1, T_start, d * dist, dyaw, pivot_xy=xy0)
            T_end = self.tracks[o](np.array([t_p1 + 1e-9]), np.eye(4)[None])[0]
            self.tracks[o].rest(t_p1, T_end)
            self.objects[o] = T_end
        # The hand leaves the object.
        t_l0 = t_p1 + self.rng.uniform(0.05, 0.3) / v
        t_l1 = t_l0 + self.rng.uniform(0.3, 0.6) / v
        self._stroke(t_l0, t_l1, -d3 * self.rng.uniform(0.02, 0.04))
        self.xy_free_at = t_l1
        return self._end("push", base, start, t_l1)

    def locate(self, obj: int) -> Segment:
        if self.held is not None:
            raise ValueError("locate while holding an object")
        start, v = self.now, self._v()
        T_o = self.objects[self._stack_top(obj)]
        xy0 = T_o[:2, 3]
        ang = self.rng.uniform(-np.pi, np.pi)
        d = np.array([np.cos(ang), np.sin(ang), 0.0])
        # Two ways of demonstrating it: near the table, rising over the object and down again
        # behind it (skills.md), or at one height just over its top.
        on_table = self.rng.random() < 0.5
        top = T_o[2, 3]
        h = self.rng.uniform(0.015, 0.03) if on_table else top + self.rng.uniform(0.02, 0.045)
        before, after = self.rng.uniform(0.10, 0.14), self.rng.uniform(0.07, 0.11)
        S = np.array([*(xy0 - d[:2] * before), h])
        E = np.array([*(xy0 + d[:2] * after), h])
        R_loc = rot_z(ang) @ _DOWN @ _small_tilt(self.rng, 4.0)
        self._close_fingers(v)
        t_rot0 = max(self.now, self.xy_free_at)
        arrive = self._approach(S, v, pre_height=h + self.rng.uniform(0.02, 0.06))
        self._turn(t_rot0, arrive - 0.1 / v, R_loc)
        p = self._p()
        t_g0 = arrive + self.rng.uniform(0.0, 0.25) / v
        t_g1 = t_g0 + (0.5 + float(np.linalg.norm(E[:2] - S[:2])) / 0.12) / v
        self._stroke(t_g0, t_g1, np.array([E[0] - p[0], E[1] - p[1], 0.0]))
        if on_table:
            # Over the object: up before its near face, down behind its far face.
            rel = ang - yaw_from_matrix(T_o[:3, :3])
            half = 0.03 * (abs(np.cos(rel)) + abs(np.sin(rel)))  # its half length along d
            lift = top + self.rng.uniform(0.015, 0.035) - h

            def when(x: float) -> float:
                """The time the glide (minimum jerk from -before to +after) passes x."""
                tau = np.linspace(0.0, 1.0, 2001)
                s_ = tau**3 * (10 - 15 * tau + 6 * tau**2)
                along = -before + (before + after) * s_
                return float(t_g0 + np.interp(x, along, tau) * (t_g1 - t_g0))

            m = self.rng.uniform(0.005, 0.015)
            self._stroke(when(-half - 0.06), when(-half - m), np.array([0.0, 0.0, lift]))
            self._stroke(when(half + m), when(min(half + 0.06, after)), np.array([0.0, 0.0, -lift]))
        self.xy_free_at = t_g1
        return self._end("locate", obj, start, t_g1)

    def touch(self, obj: int) -> Segment:
        """Reach for ``obj``, close the fingers on it and let go without lifting it.

        The approach of a pick up (open fingers, descent onto the grasp, a pause, the
        fingers closing on the cube) on an object that stays where it is: nothing is
        held, so it is a ``locate`` by the skill definitions (the rise after it a
        ``move_to``). It ends when the fingers have closed.
        """
        if self.held is not None:
            raise ValueError("touch while holding an object")
        start, v = self.now, self._v()
        t_close1 = self._reach_and_close(self.objects[self._stack_top(obj)], start, v)
        self.xy_free_at = t_close1
        return self._end("locate", obj, start, t_close1)

    # -- evaluation ----------------------------------------------------------
    def end_time(self) -> float:
        return max(
            self.now, self.position.end_time(), self.aperture.free_at(), self.rotation.free_at()
        )

    def hand_poses(self, t: FloatArray) -> FloatArray:
        """True TCP poses (n, 4, 4) in the reference frame."""
        return transform_from_Rp(self.rotation(t), self.position(t))

    def object_poses(self, t: FloatArray, T_ref_tcp: FloatArray) -> dict[int, FloatArray]:
        """True marker poses (n, 4, 4) of every object."""
        return {i: track(t, T_ref_tcp) for i, track in self.tracks.items()}
