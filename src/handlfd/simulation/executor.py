"""Reproduce a demonstration on the simulated arm: plans, closed-loop execution, success checks.

Two modes (thesis 4.4.1):

- ``replay``: the TCP follows the demonstrated trajectory through IK; the
  gripper follows the open/closed state of the hand.
- ``segmented``: per segment, ``move_to`` / ``move_with`` become straight
  point-to-point motions, the gripper closes at the end of ``pick_up`` and the
  robot waits until the grasp is secure, opens at the end of ``place`` /
  ``stack`` and waits until it is open; approaches, ``push`` and ``locate``
  follow the demonstrated path.

Both run on MuJoCo physics: position-controlled joints (gravity compensated)
track a joint trajectory retimed to the iiwa's velocity limits; cubes are
free bodies held only by friction.
"""

from __future__ import annotations

import itertools
import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Protocol

import numpy as np
from numpy.typing import NDArray

from handlfd.errors import HandlfdError
from handlfd.geometry import (
    invert_transform,
    matrix_from_quat,
    quat_from_matrix,
    rot_z,
    rotation_from_zy,
    transform_from_pq,
    transform_from_Rp,
)
from handlfd.simulation.clearance import CLEARANCE_M, END_ZONE_M, LEAVE_ZONE_M
from handlfd.simulation.ik import IKSolver, UnreachableError
from handlfd.simulation.scene import (
    ACCELERATION_LIMITS,
    ARM_JOINTS,
    CUBE_HALF_M,
    FINGER_JOINTS,
    SceneConfig,
    arm_joints,
    auto_base,
    build_model,
    cube_pose_from_marker,
    pulled_into_reach,
    reach_margin,
    reach_margins,
    velocity_limits,
)
from handlfd.skills.program import Program, ProgramError

FloatArray = NDArray[np.float64]


class Demonstrated(Protocol):
    """What the simulation reads of a processed demonstration (processing's
    ``Demonstration`` is one): the TCP path, the fingers' aperture, the objects."""

    t: FloatArray
    p_ref_tcp: FloatArray
    q_ref_tcp: FloatArray
    aperture: FloatArray
    hand_valid: NDArray[np.bool_]
    object_ids: NDArray[np.int64]
    p_ref_obj: FloatArray
    q_ref_obj: FloatArray


OPEN_M = 0.05  # each finger: 10 cm opening
CLOSED_M = 0.0  # commanded into the object: the force limit does the holding
CONTROL_DT = 0.01
SUCCESS_TOL_M = 0.02
#: A push that leaves its cube farther than this [m] from where the task wants it is pushed
#: again; a grasp whose fingers close to less than GRASP_MIN_OPENING_M apart (on nothing) or
#: off the cube's centre by more than GRASP_MAX_OFFSET_M is made again; MAX_CORRECTIONS each.
PUSH_TOL_M = 0.006  # 6 mm: a cube pushed on its corner falls up to 1 cm short
#: A generated motion (DMP, TP-GMM) whose end misses its goal by more than GENERATED_TOL_M
#: is bent onto it (a via-point at the goal, the offset blended in smoothly along the path)
#: when it misses by at most GENERATED_MAX_FIX_M; farther, the planner's motion runs. A step
#: whose TCP ends farther than STEP_TOL_M from where the plan ends it did not reach its goal.
GENERATED_TOL_M = 0.01
GENERATED_MAX_FIX_M = 0.05
STEP_TOL_M = 0.01
GRASP_MIN_OPENING_M = 0.02
GRASP_MAX_OFFSET_M = 0.02
MAX_CORRECTIONS = 2


@dataclass
class Phase:
    """A piece of the plan: a TCP path, the gripper command, and whether to wait after it."""

    name: str
    t: FloatArray  # (n,) times [s] of the path (relative spacing matters)
    T: FloatArray  # (n, 4, 4) TCP poses
    gripper: float  # finger target [m] during the phase
    wait_for: Literal["none", "grasp", "release"] = "none"
    object: int | None = None
    #: Cubes this motion must keep clear of, and the cube it carries (measured in execution).
    obstacles: tuple[int, ...] = ()
    held: int | None = None
    #: Least clearance [m] the plan has to the obstacles (from :mod:`clearance`), if planned,
    #: where it is required: farther than the zones [m] from the start and the goal.
    planned_clearance_m: float | None = None
    start_zone_m: float = END_ZONE_M
    end_zone_m: float = END_ZONE_M
    #: A travel with a generated motion (DMP, TP-GMM): True; the planner's although one was
    #: given: False; not a travel or none given: None.
    generated: bool | None = None
    #: What a travel runs ("planner", or the generated motions' name, "... (corrected)" when
    #: bent onto its goal) and why not the generated one; how far the generated motion's own
    #: end was from the goal [m].
    motion: str | None = None
    motion_note: str | None = None
    generated_end_error_m: float | None = None
    #: The object's marker pose (4, 4) this phase must leave it at (a push) or finds it at (a
    #: grasp): what execution checks on the simulated objects and corrects.
    goal: FloatArray | None = None
    #: The program step (1-based) the phase belongs to.
    step: int | None = None
    #: Poses of this phase that were out of the arm's reach and were pulled into it
    #: (:func:`fit_to_reach`): how many and the farthest [m]; how much of a locate glide
    #: beyond the object was cut off to stay in reach [m].
    clamped: int = 0
    clamped_m: float = 0.0
    shortened_m: float = 0.0
    #: The poses (n,) of a glide that pass over its object (the ones that locate it).
    at_object: NDArray[np.bool_] | None = None
    #: The step as a user reads it ("stack cube 3 onto cube 1").
    what: str | None = None

    def required(self) -> NDArray[np.bool_]:
        """The poses (n,) that must be reached where planned, or the skill is not done: a
        descent, grasp, release, and a push at pushing height (its way there may move)."""
        n = self.T.shape[0]
        if self.name in ("grasp", "release") or self.name.endswith(" descent"):
            return np.ones(n, bool)
        if self.name == "push":
            return self.T[:, 2, 3] <= PUSH_HEIGHT_M + 1e-6
        return np.zeros(n, bool)


@dataclass
class ExecutionResult:
    mode: str
    success: bool
    objects: dict[str, dict[str, Any]]
    path_length_m: float
    sim_time_s: float
    wall_time_s: float
    events: list[dict[str, Any]] = field(default_factory=list)
    joint_trajectory: FloatArray = field(default_factory=lambda: np.zeros((0, 9)))
    #: Per program step: what it is, which motion its travel ran (and why not the generated
    #: one), how far the generated motion's end was from the goal, how far the TCP ended
    #: from where the plan ends the step, and whether it reached it (within STEP_TOL_M).
    steps: list[dict[str, Any]] = field(default_factory=list)
    #: The part of ``path_length_m`` that corrections added (pushes again, grasps made
    #: again, the ways back to the plan).
    correction_path_m: float = 0.0

    def to_json(self) -> dict[str, Any]:
        return {
            "mode": self.mode,
            "success": self.success,
            "objects": self.objects,
            "steps": self.steps,
            "path_length_m": self.path_length_m,
            "correction_path_m": self.correction_path_m,
            "sim_time_s": self.sim_time_s,
            "wall_time_s": self.wall_time_s,
            "events": self.events,
        }


# -- planning ---------------------------------------------------------------


def _gripper_closed_states(aperture: FloatArray, change_m: float = 0.012) -> NDArray[np.bool_]:
    """Closed / open gripper commands from the hand's aperture, by its changes.

    Holding a 6 cm cube (about 6.5-7 cm) and closing on nothing (1-2 cm) both
    mean "closed" for a gripper, and how far a hand opens varies: one threshold
    (the thesis's mean) mixes them up. Instead the fingers "close" when the
    aperture has fallen ``change_m`` below its maximum since they last opened,
    and "open" when it has risen ``change_m`` above its minimum since they closed.
    """
    a = np.nan_to_num(aperture, nan=float(np.nanmedian(aperture)))
    out = np.zeros(a.size, dtype=bool)
    # Start closed when the hand starts nearer its smallest than its largest aperture.
    closed = bool(a[0] < 0.5 * (np.percentile(a, 5) + np.percentile(a, 95)))
    extreme = a[0]
    for i, v in enumerate(a):
        if closed:
            extreme = min(extreme, v)
            if v > extreme + change_m:
                closed, extreme = False, v
        else:
            extreme = max(extreme, v)
            if v < extreme - change_m:
                closed, extreme = True, v
        out[i] = closed
    return out


def _poses(demo: Demonstrated, a: int = 0, b: int | None = None) -> FloatArray:
    sl = slice(a, b)
    return transform_from_pq(demo.p_ref_tcp[sl], demo.q_ref_tcp[sl])


def plan_replay(demo: Demonstrated) -> list[Phase]:
    """The whole demonstration as one TCP path, the gripper switching with the hand."""
    ok = demo.hand_valid
    if not ok.all():
        raise HandlfdError(
            "the demonstration has hand gaps too long to fill; replay needs the "
            "whole TCP trajectory (process with a larger --max-gap or re-record)."
        )
    closed = _gripper_closed_states(demo.aperture)
    phases = []
    edges = [0, *(np.flatnonzero(np.diff(closed.astype(int))) + 1).tolist(), demo.t.size]
    for a, b in itertools.pairwise(edges):
        b_incl = min(b + 1, demo.t.size)
        phases.append(
            Phase(
                "replay",
                demo.t[a:b_incl],
                _poses(demo, a, b_incl),
                CLOSED_M if closed[a] else OPEN_M,
            )
        )
    return phases


def _p2p(
    T0: FloatArray, T1: FloatArray, duration: float, dt: float = 1 / 30
) -> tuple[FloatArray, FloatArray]:
    """A straight minimum-jerk TCP motion from T0 to T1 (position line, orientation slerp)."""
    from scipy.spatial.transform import Rotation, Slerp

    n = max(int(np.ceil(duration / dt)) + 1, 3)
    tau = np.linspace(0, 1, n)
    s = tau**3 * (10 - 15 * tau + 6 * tau**2)
    p = T0[:3, 3] + s[:, None] * (T1[:3, 3] - T0[:3, 3])
    R = Slerp([0, 1], Rotation.from_matrix(np.stack([T0[:3, :3], T1[:3, :3]])))(s).as_matrix()
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, :3] = R
    T[:, :3, 3] = p
    return tau * duration, T


def _lifted(T: FloatArray, height: float) -> FloatArray:
    """The pose ``height`` [m] higher in the world (same orientation)."""
    out = T.copy()
    out[2, 3] += height
    return out


def _p2p_speed(T0: FloatArray, T1: FloatArray, speed: float = 0.25, min_s: float = 0.6) -> float:
    return max(min_s, float(np.linalg.norm(T1[:3, 3] - T0[:3, 3])) / speed)


def _chain(*moves: tuple[FloatArray, FloatArray]) -> tuple[FloatArray, FloatArray]:
    """Concatenate (t, T) pieces into one path with increasing time."""
    ts, Ts, t0 = [], [], 0.0
    for k, (t, T) in enumerate(moves):
        if k:
            t, T = t[1:], T[1:]
        ts.append(t + t0)
        Ts.append(T)
        t0 = ts[-1][-1] if ts[-1].size else t0
    return np.concatenate(ts), np.concatenate(Ts)


RISE_CLEAR_M = 0.07  # TCP height above the highest marker after an empty rise [m]
RISE_CLEAR_HELD_M = 0.11  # ... and when carrying a cube (its bottom 4-5 cm below the TCP)
PRE_GRASP_M = 0.075  # pre-grasp height above the grasp pose [m]: fingertips clear the top
TRANSIT_CLEAR_M = 0.035  # TCP height above another cube's top that its fingertips clear [m]
TRANSIT_CLEAR_HELD_M = 0.085  # ... and when carrying a cube below the fingers
RELEASE_ABOVE_M = 0.008  # the gripper opens this far above the set-down pose [m]
PRE_PLACE_M = 0.04  # pre-place height above the set-down pose [m]
PUSH_CONTACT_M = 0.03 + 0.013  # cube half size + the closed fingers' half width (+1 mm)
PUSH_HEIGHT_M = 0.035  # TCP height while pushing: fingertips 2 cm above the table


def gripper_grasp(T_obj_tcp: FloatArray) -> FloatArray:
    """The demonstrated grasp made right for a parallel gripper on a cube.

    A hand's grasp estimate is off by millimetres to centimetres and may tilt;
    two rigid fingers must straddle the cube squarely: the TCP on the cube's
    vertical axis, its approach axis straight down, the fingers closing on two
    faces (the demonstrated heading snapped to the nearest face), at the
    demonstrated depth below the marker (clipped to 1.5-3.5 cm).
    """
    x = T_obj_tcp[:3, 0]
    yaw = float(np.arctan2(x[1], x[0]))
    yaw = float(np.round(yaw / (np.pi / 2)) * (np.pi / 2))
    depth = float(np.clip(T_obj_tcp[2, 3], -0.035, -0.015))
    return transform_from_Rp(rot_z(yaw) @ np.diag([1.0, -1.0, -1.0]), np.array([0.0, 0.0, depth]))


def _transit(
    current: FloatArray,
    goal: FloatArray,
    poses: dict[int, FloatArray],
    ignore: set[int],
    holding: bool,
) -> tuple[FloatArray, FloatArray]:
    """A point-to-point motion to ``goal`` that does not sweep through other objects.

    The straight line is kept unless it passes over another object (within the
    gripper's reach of it, 9 cm) too low (the fingertips, or a held cube, would
    touch its top); then the robot goes up, across at a safe height and down.
    """
    tt, TT = _p2p(current, goal, _p2p_speed(current, goal))
    below = TRANSIT_CLEAR_HELD_M if holding else TRANSIT_CLEAR_M
    others = [T for k, T in poses.items() if k not in ignore]
    blocked = any(
        np.any(
            (np.linalg.norm(TT[:, :2, 3] - T[:2, 3], axis=1) < 0.09)
            & (TT[:, 2, 3] < T[2, 3] + below)
        )
        for T in others
    )
    if not blocked:
        return tt, TT
    z_safe = max(current[2, 3], goal[2, 3], max(T[2, 3] for T in others) + below + 0.01)
    up, across = current.copy(), goal.copy()
    up[2, 3] = z_safe
    across[2, 3] = z_safe
    return _chain(
        _p2p(current, up, _p2p_speed(current, up)),
        _p2p(up, across, _p2p_speed(up, across)),
        _p2p(across, goal, _p2p_speed(across, goal)),
    )


def _push_contact_m(T: FloatArray, d: FloatArray) -> float:
    """How far behind the centre of the cube at marker pose ``T`` the TCP touches it when
    pushing along the horizontal unit vector ``d``: the half extent of the cube's footprint
    along ``d`` (its faces' directions from the marker's x and y axes) + the closed fingers'
    half width (PUSH_CONTACT_M for a face square to the push)."""
    axes = [T[:2, k] / max(float(np.linalg.norm(T[:2, k])), 1e-9) for k in (0, 1)]
    extent = CUBE_HALF_M * sum(abs(float(a @ d[:2])) for a in axes)
    return (
        PUSH_CONTACT_M - CUBE_HALF_M + float(np.clip(extent, CUBE_HALF_M, CUBE_HALF_M * np.sqrt(2)))
    )


def push_path(
    current: FloatArray,
    T0: FloatArray,
    T1: FloatArray,
    poses: dict[int, FloatArray],
    obj: int,
    run_up_m: float = 0.04,
) -> tuple[FloatArray, FloatArray] | None:
    """The TCP path (t, T) that pushes cube ``obj`` from its marker pose ``T0`` to ``T1``:
    over to ``run_up_m`` behind it, down, onto its face, along the displacement, and back
    off it (three quarters of the run-up).

    Closed vertical fingers with their flat side facing the push, in contact with the cube
    where its footprint in the pose ``T0`` reaches along the push (a face square to it, up
    to a corner for a cube turned 45 degrees: 12 mm farther back). Pushed as if square, a
    cube turned 45 degrees went on 1 cm past its goal, and back 1 cm past it on each
    correction; met at its corner, a turned cube turns towards the fingers and falls short
    by up to 1 cm, which a correction (:data:`PUSH_TOL_M`) makes up. The palm turned along
    the push when across it would clip a tall neighbour. None when there is nothing to
    push (under 5 mm).
    """
    p0, p1 = T0[:3, 3], T1[:3, 3]
    if np.linalg.norm(p1[:2] - p0[:2]) <= 0.005:
        return None
    d = np.append((p1[:2] - p0[:2]) / np.linalg.norm(p1[:2] - p0[:2]), 0.0)
    contact_m = _push_contact_m(T0, d)
    R = rotation_from_zy(np.array([0.0, 0.0, -1.0]), np.cross([0.0, 0.0, 1.0], d))
    # The closed fingers are square; the palm is long. Turn the palm along the push
    # when across it would clip a tall neighbour (a stack beside the path).
    track = [p0[:2] - d[:2] * (contact_m + run_up_m), p1[:2] - d[:2] * contact_m]
    tall = [T[:2, 3] for k, T in poses.items() if k != obj and T[2, 3] > PALM_LOW_M]
    R90 = R @ rot_z(np.pi / 2)
    if _palm_clearance(R90, track, tall) > _palm_clearance(R, track, tall) and (
        _palm_clearance(R, track, tall) < PALM_CLEARANCE_M
    ):
        R = R90

    def pose_at(xy: FloatArray) -> FloatArray:
        return transform_from_Rp(R, np.array([xy[0], xy[1], PUSH_HEIGHT_M]))

    start = pose_at(p0[:2] - d[:2] * (contact_m + run_up_m))
    contact = pose_at(p0[:2] - d[:2] * contact_m)
    finish = pose_at(p1[:2] - d[:2] * contact_m)
    leave = pose_at(p1[:2] - d[:2] * (contact_m + 0.75 * run_up_m))
    above = _lifted(start, 0.05)
    # From beside the cube (a push again after a push): up over it before going round.
    up = current.copy()
    up[2, 3] = p0[2] + 0.05
    lift = [_p2p(current, up, _p2p_speed(current, up))] if current[2, 3] < up[2, 3] else []
    return _chain(
        *lift,
        _transit(up if lift else current, above, poses, {obj}, holding=False),
        _p2p(above, start, _p2p_speed(above, start, speed=0.1)),
        _p2p(start, contact, 0.6),
        _p2p(contact, finish, _p2p_speed(contact, finish, speed=0.08)),
        _p2p(finish, leave, 0.5),
    )


#: A source of generated motions: step index, start and goal TCP poses -> (t, T) or None,
#: the motion's end as generated; or (t, T, end error [m]) when the motion's goal is not the
#: travel's (a TP-GMM's is the human's grasp, the travel's the robot's pre-grasp pose). The
#: executor bends it onto the travel's goal or replaces it (:data:`GENERATED_TOL_M`).
MotionSource = Callable[[int, FloatArray, FloatArray], "tuple[FloatArray, ...] | None"]


def onto_goal(T: FloatArray, goal: FloatArray) -> FloatArray:
    """A path (n, 4, 4) bent to end at ``goal``: the end's position and rotation offsets
    blended in along the path with a minimum-jerk weight (0 at the start, 1 at the end)."""
    from scipy.spatial.transform import Rotation

    n = T.shape[0]
    s = np.linspace(0.0, 1.0, n)
    w = s**3 * (10 - 15 * s + 6 * s**2)
    out = T.copy()
    out[:, :3, 3] += w[:, None] * (goal[:3, 3] - T[-1, :3, 3])
    dR = Rotation.from_matrix(goal[:3, :3] @ T[-1, :3, :3].T).as_rotvec()
    out[:, :3, :3] = Rotation.from_rotvec(w[:, None] * dR).as_matrix() @ T[:, :3, :3]
    out[-1] = goal
    return out


#: The skills whose travel is a rise from where the hand let go or took hold.
RISES = ("move_to", "move_with")
#: A generated rise moves across only once this far [m] above where it starts.
RISE_FIRST_M = 0.02


def up_first(T: FloatArray) -> FloatArray:
    """A generated rise (n, 4, 4) that never goes below its start and leaves it upwards: its
    motion across follows the generated one only as it gets RISE_FIRST_M above the start.
    A DMP of a demonstrated lift-off that first dipped 1.8 cm and slid 3.5 cm dragged the
    grasped cube along the table and left it 1.5 cm off the fingers' centre."""
    out = T.copy()
    z0 = T[0, 2, 3]
    out[:, 2, 3] = np.maximum(T[:, 2, 3], z0)
    share = np.clip((out[:, 2, 3] - z0) / RISE_FIRST_M, 0.0, 1.0)
    share = np.maximum.accumulate(share)  # once across, it stays across
    out[:, :2, 3] = T[0, :2, 3] + share[:, None] * (T[:, :2, 3] - T[0, :2, 3])
    out[-1] = T[-1]
    return out


def plan_program(
    program: Program,
    motions: MotionSource | None = None,
    *,
    clearance_m: float | None = CLEARANCE_M,
    base_xy: tuple[float, float] | None = None,
    base_chosen: bool = False,
    motion_name: str = "generated",
) -> list[Phase]:
    """Phases for a task program (what ``segmented`` execution runs).

    ``motions``: generated motions (a DMP or TP-GMM per step) for the travels of
    ``pick_up``, ``place``, ``stack`` (to above the grasp or set-down pose) and the rises of
    ``move_to`` / ``move_with``; without them (or for a step without one) the planner's
    straight motions. Every travel is lifted over the cubes it does not handle where it
    would come closer than ``clearance_m`` (None: as generated or planned). A generated
    motion that ends more than :data:`GENERATED_TOL_M` from its goal is bent onto it
    (:func:`onto_goal`), or, beyond :data:`GENERATED_MAX_FIX_M`, replaced by the planner's;
    each travel says what it runs (``motion``, named ``motion_name``). ``base_xy``:
    where the robot stands; the plan is then fitted to its reach: a generated motion that
    leaves it is replaced by the planner's (the phase says which it runs: ``generated``), a
    locate glide that goes on out of reach past its object is shortened, and what is still
    out of reach is pulled into it (:func:`fit_to_reach`; ``base_chosen``: by
    :func:`auto_base`).

    ``move_to`` / ``move_with``: straight point-to-point rises, only as high as
    clearing every object needs. ``pick_up``, ``place``, ``stack``: a
    point-to-point motion to above the grasp (or set-down) pose, then straight
    down to it (open fingers straddle the cube from above: the human's low
    approach would knock objects over with a gripper's wider fingers); the
    gripper closes / opens there and the robot waits until it has. ``push``:
    the cube is pushed along its displacement from behind it with the closed,
    vertical fingers. ``locate``: the demonstrated TCP path in the object's frame.
    """
    phases: list[Phase] = []
    gripper = OPEN_M
    current = program.start_tcp.copy()
    states = program.states()  # where every object is before each step: the forward model
    grasps: dict[int, FloatArray] = {}
    sizes = program.object_sizes()  # footprints that locate steps measured

    def travel(
        i: int,
        name: str,
        goal: FloatArray,
        fallback: Any,
        ignore: set[int],
        start_zone: float = END_ZONE_M,
    ) -> Phase:
        """The phase that takes the TCP from ``current`` to ``goal``: generated or planned."""
        poses, held, obj = states[i].poses, states[i].held, program.steps[i].object
        obstacles = {k: T for k, T in poses.items() if k != held and k not in ignore}
        generated = motions(i, current, goal) if motions is not None else None
        zone = start_zone

        def cleared(tt: FloatArray, TT: FloatArray) -> tuple[Any, ...]:
            if not obstacles:
                return tt, TT, None, zone, END_ZONE_M
            from handlfd.simulation.clearance import ClearanceModel, keep_clear

            inside = None if held is None else invert_transform(grasps[held])
            c = keep_clear(
                tt,
                TT,
                ClearanceModel(obstacles, inside, measured_half_m=sizes),
                CLEARANCE_M if clearance_m is None else clearance_m,
                start_zone=zone,
                lift=clearance_m is not None,
            )
            return c.t, c.T, c.least_m, c.start_zone_m, c.end_zone_m

        result = None
        motion, note, end_error = "planner", None, None
        if generated is not None:
            tg, Tg = generated[0], generated[1]
            # The source's own miss of the step's goal, or its end against the travel's goal.
            end_error = (
                float(generated[2])
                if len(generated) > 2
                else float(np.linalg.norm(Tg[-1, :3, 3] - goal[:3, 3]))
            )
            if end_error > GENERATED_MAX_FIX_M:
                note = f"its end missed the goal by {1000 * end_error:.1f} mm"
            else:
                motion = (
                    motion_name if end_error <= GENERATED_TOL_M else f"{motion_name} (corrected)"
                )
                bent = onto_goal(Tg, goal)
                result = cleared(tg, up_first(bent) if name in RISES else bent)
                if (
                    base_xy is not None
                    and reach_margin(result[1][:, :3, 3], result[1][:, :3, :3], base_xy) < 0
                ):
                    # out of the arm's reach: the planner's motion instead
                    result, motion, note = None, "planner", "it leaves the arm's reach"
        is_generated = result is not None
        if result is None:
            result = cleared(*fallback())
        tt, TT, planned, start_zone, end_zone = result
        return Phase(
            name,
            tt,
            TT,
            gripper,
            object=obj,
            obstacles=tuple(sorted(obstacles)),
            held=held,
            planned_clearance_m=planned,
            start_zone_m=start_zone,
            end_zone_m=end_zone,
            generated=is_generated if generated is not None else None,
            motion=motion,
            motion_note=note,
            generated_end_error_m=end_error,
        )

    def plan_step(i: int, step: Any) -> None:
        """Append the phases of step ``i``."""
        nonlocal current, gripper
        skill, obj = step.skill, step.object
        poses = states[i].poses
        if skill in ("move_to", "move_with"):
            tops = max((T[2, 3] for T in poses.values()), default=0.06)
            clear = tops + (RISE_CLEAR_HELD_M if skill == "move_with" else RISE_CLEAR_M)
            end = current.copy()
            end[2, 3] = max(min(float(step.params["rise_to_z_m"]), clear), current[2, 3] + 0.03)
            start = current
            phases.append(
                travel(
                    i,
                    skill,
                    end,
                    lambda a=start, b=end: _p2p(a, b, _p2p_speed(a, b)),
                    set(),  # the cube it leaves too: its contact is the start zone
                    LEAVE_ZONE_M,  # a rise leaves a contact
                )
            )
            current = end
            return
        if skill == "pick_up":
            assert obj is not None
            grasps[obj] = gripper_grasp(step.params["grasp"])
            end = poses[obj] @ grasps[obj]
            gripper = OPEN_M
            above = _lifted(end, PRE_GRASP_M)
            start = current
            phases.append(
                travel(
                    i,
                    skill,
                    above,
                    lambda a=start, b=above, o={obj}, p=poses: _transit(a, b, p, o, holding=False),
                    set(),
                )
            )
            tt, TT = _p2p(above, end, _p2p_speed(above, end, speed=0.08))
            phases.append(Phase(f"{skill} descent", tt, TT, gripper, object=obj))
            gripper = CLOSED_M
            phases.append(Phase("grasp", tt[-1:], TT[-1:], gripper, "grasp", obj, goal=poses[obj]))
            current = end
            return
        if skill in ("place", "stack"):
            assert obj is not None
            target = states[i + 1].poses[obj]
            # Let go a few millimetres above the set-down pose: how the cube sits between the
            # robot's fingers differs a little from the human grasp, and pressing it down onto
            # another cube would shove that one.
            end = _lifted(target @ grasps[obj], RELEASE_ABOVE_M)
            above = _lifted(end, PRE_PLACE_M)
            onto = {int(step.params["onto"])} if skill == "stack" else set()
            start = current
            phases.append(
                travel(
                    i,
                    skill,
                    above,
                    lambda a=start, b=above, o={obj, *onto}, p=poses: _transit(
                        a, b, p, o, holding=True
                    ),
                    set(),
                )
            )
            tt, TT = _p2p(above, end, _p2p_speed(above, end, speed=0.08))
            phases.append(Phase(f"{skill} descent", tt, TT, gripper, object=obj))
            gripper = OPEN_M
            phases.append(Phase("release", tt[-1:], TT[-1:], gripper, "release", obj))
            current = end
            return
        if phases and phases[-1].wait_for == "release":
            # Straight from a set-down to a closed-finger skill: leave the released cube with
            # the fingers still open, or closing them would grasp it again.
            up = _lifted(current, 2 * CUBE_HALF_M + 0.02)
            tt, TT = _p2p(current, up, _p2p_speed(current, up))
            phases.append(Phase(skill, tt, TT, OPEN_M, object=obj))
            current = up
        gripper = CLOSED_M
        if skill == "push" and obj is not None:
            T0, T1 = poses[obj], states[i + 1].poses[obj]
            others = {k: T for k, T in poses.items() if k != obj}
            pushed = push_path(current, T0, T1, poses, obj)
            if pushed is not None and push_blocked(pushed[1], others) is not None:
                # Another cube where the fingers come down behind this one: a short run-up.
                short = push_path(current, T0, T1, poses, obj, PUSH_SHORT_RUN_UP_M)
                if short is not None and push_blocked(short[1], others) is None:
                    pushed = short
            if pushed is not None:
                tt, TT = pushed
                phases.append(Phase(skill, tt, TT, gripper, object=obj, goal=T1))
                current = TT[-1]
            return
        if skill == "locate" and obj is not None:
            path = _clear_of_others(poses[obj] @ step.params["path_in_object"], poses, obj)
            t_glide = np.linspace(0.0, max(step.duration_s, 0.5), path.shape[0])
            planned = None
            if clearance_m is not None:
                # The hand glided past the object with its fingertips; the gripper's palm is
                # 15 cm long: the whole glide goes up until it keeps the clearance from every
                # cube, the located one too (a glide near the table knocked it over).
                from handlfd.simulation.clearance import ClearanceModel, lifted_clear

                path, planned = lifted_clear(
                    path, ClearanceModel(poses, measured_half_m=sizes), clearance_m
                )
            shortened = 0.0
            if base_xy is not None:
                path, t_glide, shortened = _glide_in_reach(path, t_glide, poses[obj], base_xy)
            tt, TT = _chain(
                _transit(current, path[0], poses, {obj}, holding=False),
                (t_glide, path),
            )
            phases.append(
                Phase(
                    skill,
                    tt,
                    TT,
                    gripper,
                    object=obj,
                    obstacles=tuple(sorted(poses)) if clearance_m is not None else (),
                    planned_clearance_m=planned,
                    shortened_m=shortened,
                    at_object=_near(TT, poses[obj]),
                )
            )
            current = path[-1]
            return
        raise ProgramError(f"the executor has no motion for skill {skill!r}.")

    for i, step in enumerate(program.steps):
        first = len(phases)
        plan_step(i, step)
        for ph in phases[first:]:
            ph.step, ph.what = i + 1, describe_step(step)
    if base_xy is not None:
        steps = [describe_step(s) for s in program.steps]
        fit_to_reach(phases, base_xy, steps, base_chosen=base_chosen)
    return phases


def describe_step(step: Any) -> str:
    """A step as a user reads it: "stack cube 3 onto cube 1"."""
    what = step.skill.replace("_", " ")
    if step.object is not None:
        what += f" cube {step.object}"
    if step.skill == "stack" and "onto" in step.params:
        what += f" onto cube {int(step.params['onto'])}"
    return what


#: A locate glide's poses this near [m, horizontally] its object are the ones that locate it.
LOCATE_NEAR_M = 0.10


def _near(T: FloatArray, T_obj: FloatArray) -> NDArray[np.bool_]:
    return np.asarray(np.linalg.norm(T[:, :2, 3] - T_obj[:2, 3], axis=1) <= LOCATE_NEAR_M)


def _glide_in_reach(
    path: FloatArray, t: FloatArray, T_obj: FloatArray, base_xy: tuple[float, float]
) -> tuple[FloatArray, FloatArray, float]:
    """A locate glide (n, 4, 4) cut to its stretch in reach that passes over its object the
    longest, and how long the cut-off stretches were [m]; unchanged when it is all in reach,
    or when no stretch in reach passes over the object (:func:`fit_to_reach` pulls it in)."""
    ok = reach_margins(path[:, :3, 3], path[:, :3, :3], base_xy) >= 0
    if ok.all():
        return path, t, 0.0
    near = _near(path, T_obj)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], ok.astype(int), [0]])))
    runs = [(a, b) for a, b in zip(edges[::2], edges[1::2], strict=True) if b - a >= 2]
    if not runs:
        return path, t, 0.0
    a, b = max(runs, key=lambda r: (int(near[r[0] : r[1]].sum()), r[1] - r[0]))
    if not near[a:b].any():
        return path, t, 0.0
    steps = np.linalg.norm(np.diff(path[:, :3, 3], axis=0), axis=1)
    removed = float(steps[:a].sum() + steps[b - 1 :].sum())
    return path[a:b], t[a:b] - t[a], removed


def fit_to_reach(
    phases: list[Phase],
    base_xy: tuple[float, float],
    steps: list[str] | None = None,
    *,
    base_chosen: bool = False,
) -> None:
    """Pull every pose out of the arm's reach (with the base at ``base_xy``) into it, in
    place (:func:`pulled_into_reach`; shared end poses move alike, so the plan stays
    continuous), and note it on the phase (``clamped``, ``clamped_m``).

    Raises
    ------
    UnreachableError
        When a pose the skill needs where it is (:meth:`Phase.required`) is out of reach;
        the message names the step (``steps``: their descriptions). ``base_chosen``: the
        base was placed by :func:`auto_base` (no base reaches the whole task).
    """
    for ph in phases:
        m = reach_margins(ph.T[:, :3, 3], ph.T[:, :3, :3], base_xy)
        out = m < 0
        if not out.any():
            continue
        need = ph.required() & out
        if need.any():
            what = {"grasp": "grasp", "release": "set-down", "push": "push"}.get(
                ph.name, "approach to the object" if ph.name.endswith("descent") else ph.name
            )
            step = "" if ph.step is None else f"step {ph.step}"
            if ph.step is not None and steps is not None:
                step += f" ({steps[ph.step - 1]})"
            where = f"the robot base at ({base_xy[0]:.2f}, {base_xy[1]:.2f}) m"
            if base_chosen:
                where += ", where it reaches the most of the task (none reaches all of it)"
            raise UnreachableError(
                f"{step or ph.name}: the {what} is out of the arm's reach, "
                f"{1000 * float(-m[need].min()):.0f} mm beyond it from {where}; "
                "move the object nearer the others, or place the base yourself "
                "(--base X,Y[,YAW_DEG])."
            )
        pulled = pulled_into_reach(ph.T, base_xy)
        ph.clamped = int(out.sum())
        ph.clamped_m = float(np.max(np.linalg.norm(pulled[:, :3, 3] - ph.T[:, :3, 3], axis=1)))
        ph.T = pulled


#: Palm half extents [m] across and along the finger axis (gripper.xml) and how far it is
#: above the TCP; a cube whose top (its pose: the marker) is above PALM_LOW_M reaches the
#: palm while pushing (a stack of two does, a cube on the table does not).
PALM_HALF_M = (0.03, 0.075)
PALM_LOW_M = PUSH_HEIGHT_M + 0.04 - 0.005
PALM_CLEARANCE_M = 0.015


def _palm_clearance(R: FloatArray, track: list[FloatArray], centres: list[FloatArray]) -> float:
    """Smallest gap [m] between the palm swept along ``track`` and cubes at ``centres``."""
    if not centres:
        return np.inf
    a, b = track
    gaps = []
    for s in np.linspace(0.0, 1.0, 11):
        xy = a + s * (b - a)
        for c in centres:
            local = R[:2, :2].T @ (c - xy)
            gaps.append(
                max(abs(local[0]) - PALM_HALF_M[0], abs(local[1]) - PALM_HALF_M[1]) - CUBE_HALF_M
            )
    return float(min(gaps))


#: The closed fingers reach this far [m] from the TCP axis (half their 2.4 cm square's
#: diagonal) and 1.5 cm below the TCP; the palm's underside is 6.5 cm above it.
FINGERS_REACH_M = 0.012 * np.sqrt(2)
FINGERTIPS_BELOW_TCP_M = 0.015
PALM_ABOVE_TCP_M = 0.065
#: The run-up [m] of a push whose usual 4 cm would bring the fingers onto another cube, or
#: out of the arm's reach.
PUSH_SHORT_RUN_UP_M = 0.004
#: A push again after a push is not made where it would come this close [m] to another cube.
PUSH_AGAIN_CLEAR_M = 0.004


def push_blocked(T: FloatArray, others: dict[int, FloatArray]) -> tuple[int, float] | None:
    """The first cube (marker id, gap [m]) that the closed fingers or the palm along the TCP
    path ``T`` (n, 4, 4) would come within PUSH_AGAIN_CLEAR_M of, or None. Cubes are their
    6 cm footprints at their marker poses (top faces); the fingers a 2.4 cm square, the
    palm its 6 x 15 cm footprint above them. The path's first poses straight above its
    start (where the robot is) are not checked."""
    moved = np.linalg.norm(T[:, :2, 3] - T[0, :2, 3], axis=1) > 0.01
    for Tk in T[int(np.argmax(moved)) :] if moved.any() else T[:0]:
        xy, z = Tk[:2, 3], Tk[2, 3]
        for k, Tc in others.items():
            top = Tc[2, 3]
            yaw = np.arctan2(Tc[1, 0], Tc[0, 0])
            c, s = np.cos(yaw), np.sin(yaw)
            local = np.array([[c, s], [-s, c]]) @ (xy - Tc[:2, 3])
            out = np.maximum(np.abs(local) - CUBE_HALF_M, 0.0)
            if z - FINGERTIPS_BELOW_TCP_M < top:
                gap = float(np.hypot(*out)) - FINGERS_REACH_M
                if gap < PUSH_AGAIN_CLEAR_M:
                    return k, gap
            if z + PALM_ABOVE_TCP_M < top:
                gap = _palm_clearance(Tk[:3, :3], [xy, xy], [Tc[:2, 3]])
                if gap < PUSH_AGAIN_CLEAR_M:
                    return k, gap
    return None


#: How far [m] a locate glide keeps above the top of objects other than its target.
LOCATE_CLEARANCE_M = 0.02


def _clear_of_others(path: FloatArray, poses: dict[int, FloatArray], target: int) -> FloatArray:
    """A locate glide lifted over every object but its target (e.g. a cube stacked on it)."""
    path = path.copy()
    for k, T in poses.items():
        if k == target:
            continue
        near = np.linalg.norm(path[:, :2, 3] - T[:2, 3], axis=1) < CUBE_HALF_M + 0.03
        top = T[2, 3] + CUBE_HALF_M + LOCATE_CLEARANCE_M
        path[near, 2, 3] = np.maximum(path[near, 2, 3], top)
    return path


def _symmetric_choice(T: FloatArray, R_prev: FloatArray) -> FloatArray:
    """The parallel gripper is symmetric: T or T turned by pi about its z, whichever is nearer."""
    flipped = T.copy()
    flipped[:3, :3] = T[:3, :3] @ rot_z(np.pi)

    def dist(R: FloatArray) -> float:
        return float(np.arccos(np.clip((np.trace(R_prev.T @ R) - 1) / 2, -1, 1)))

    return flipped if dist(flipped[:3, :3]) < dist(T[:3, :3]) else T


def _retime(q: FloatArray, t: FloatArray, vmax: FloatArray, amax: FloatArray) -> FloatArray:
    """Times stretched so that no joint exceeds its velocity or acceleration limit.

    Velocity: each interval at least max_j |dq_j| / (0.9 vmax_j). Acceleration: where
    the change of velocity between neighbouring intervals exceeds a dt, both are
    stretched, a few passes (a conservative time scaling, not an optimal one).
    """
    if q.shape[0] < 2:
        return t - t[0]
    dq = np.diff(q, axis=0)
    dt = np.maximum(np.diff(t), np.max(np.abs(dq) / (0.9 * vmax), axis=1))
    dt = np.maximum(dt, 1e-4)
    for _ in range(20):
        v = dq / dt[:, None]
        acc = np.abs(np.diff(v, axis=0)) / (0.5 * (dt[1:] + dt[:-1]))[:, None]
        ratio = np.max(acc / (0.9 * amax), axis=1)
        if np.all(ratio <= 1.0):
            break
        scale = np.sqrt(np.maximum(ratio, 1.0))
        dt[1:] *= np.where(ratio > 1.0, scale, 1.0)
        dt[:-1] *= np.where(ratio > 1.0, scale, 1.0)
    return np.concatenate([[0.0], np.cumsum(dt)])


def _plan_with(
    program: Program,
    motions: MotionSource | None,
    scene: SceneConfig | None,
    clearance_m: float | None,
    motion_name: str = "generated",
) -> tuple[list[Phase], SceneConfig]:
    """The plan (with generated motions) and the scene it runs in.

    The base is placed for the task's own poses (the planner's plan); the plan is then
    fitted to the arm's reach from there (:func:`plan_program`).
    """
    given = scene is not None and scene.base_xyz is not None
    scene = _placed(
        scene or SceneConfig(), plan_program(program, clearance_m=clearance_m), program.objects
    )
    base_xy = scene.base_xyz[:2]  # type: ignore[index]
    phases = plan_program(
        program,
        motions,
        clearance_m=clearance_m,
        base_xy=base_xy,
        base_chosen=not given,
        motion_name=motion_name,
    )
    return phases, scene


def _placed(scene: SceneConfig, phases: list[Phase], objects: dict[int, FloatArray]) -> SceneConfig:
    """The scene with its robot base placed (:func:`auto_base`) unless it has one: a task's
    plan must reach the poses its skills need (:meth:`Phase.required`) and the most of the
    rest; a replay every pose."""
    if scene.base_xyz is not None:
        return scene
    from dataclasses import replace

    planned = np.concatenate([ph.T for ph in phases])
    required = wanted = None
    if any(ph.step is not None for ph in phases):
        required = np.concatenate([ph.required() for ph in phases])
        wanted = np.concatenate(
            [ph.at_object if ph.at_object is not None else ph.required() for ph in phases]
        )
    objs = np.array([T[:2, 3] for T in objects.values()]).reshape(-1, 2)
    bx, by, yaw = auto_base(planned[:, :3, 3], planned[:, :3, :3], objs, required, wanted)
    return replace(scene, base_xyz=(bx, by, 0.0), base_yaw=yaw)


def execute(
    initial: dict[int, FloatArray],
    phases: list[Phase],
    *,
    mode: str,
    expected: dict[int, FloatArray],
    scene: SceneConfig | None = None,
    video: Any = None,
) -> ExecutionResult:
    """Run the plan on physics and check the result.

    ``initial``: each object's marker pose (4, 4) at the start; ``expected``:
    where each object's marker should end [m]. ``video``: a callable
    ``(model, data) -> None`` called at 30 Hz of simulated time (the renderer).
    """
    import mujoco

    scene = _placed(scene or SceneConfig(), phases, initial)
    wall0 = time.perf_counter()
    cubes = {
        int(m): cube_pose_from_marker(T[:3, 3], quat_from_matrix(T[:3, :3]))
        for m, T in initial.items()
    }
    model = build_model(scene, cubes)
    data = mujoco.MjData(model)
    ik_model = build_model(scene, {})
    ik = IKSolver(ik_model)
    joints = arm_joints(model)
    arm_qpos = np.array([model.joint(j).qposadr[0] for j in joints])
    vmax = velocity_limits(joints)
    amax = ACCELERATION_LIMITS if tuple(joints) == ARM_JOINTS else np.full(len(joints), 4.0)
    act_of = {int(model.actuator_trnid[a, 0]): a for a in range(model.nu)}
    arm_act = np.array([act_of[model.joint(j).id] for j in joints])
    finger_act = np.array([act_of[model.joint(f).id] for f in FINGER_JOINTS])
    finger_qpos = [model.joint("finger_left").qposadr[0], model.joint("finger_right").qposadr[0]]
    finger_dof = [model.joint("finger_left").dofadr[0], model.joint("finger_right").dofadr[0]]

    # IK for every phase, from the previous solution on (the first from home,
    # on the gripper branch nearer the home wrist).
    first = phases[0].T[0]
    if _symmetric_choice(first, ik.tcp_pose()[:3, :3]) is not first:
        ik.flipped = True
    joint_paths = []
    for ph in phases:
        q = ik.solve_path(ph.T, f"{mode} {ph.name}", ph.t)
        joint_paths.append((_retime(q, ph.t, vmax, amax), q))
    # Start at the first configuration, settle the cubes.
    data.qpos[arm_qpos] = joint_paths[0][1][0]
    data.ctrl[arm_act] = joint_paths[0][1][0]
    data.ctrl[finger_act] = phases[0].gripper
    data.qpos[finger_qpos] = phases[0].gripper
    mujoco.mj_forward(model, data)
    events: list[dict[str, Any]] = []
    table_id = model.geom("table").id
    # Arm links and the gripper palm must not touch the table; the base stands on it and
    # the fingertips may brush it while pushing.
    mount = model.body("robot_mount").id

    def under_mount(b: int) -> bool:
        """A robot body below the base (the base, a direct child of the mount, excluded)."""
        if model.body_parentid[b] == mount:
            return False
        while b > 0:
            b = int(model.body_parentid[b])
            if b == mount:
                return True
        return False

    robot_geoms = {
        g
        for g in range(model.ngeom)
        if under_mount(int(model.geom_bodyid[g]))
        and not model.body(model.geom_bodyid[g]).name.startswith("finger")
    }
    gripper_and_arm = [g for g in range(model.ngeom) if under_mount(int(model.geom_bodyid[g]))]
    cube_geoms = {
        m: [g for g in range(model.ngeom) if model.geom_bodyid[g] == model.body(f"cube{m}").id]
        for m in cubes
    }

    def clearance_now(ph: Phase) -> float:
        """Least distance [m] from the robot (and the cube it holds) to the phase's obstacles."""
        moving = gripper_and_arm + (cube_geoms.get(ph.held, []) if ph.held is not None else [])
        return min(
            mujoco.mj_geomDistance(model, data, g, h, 0.1, None)
            for k in ph.obstacles
            for h in cube_geoms.get(k, [])
            for g in moving
        )

    steps_per_ctrl = max(1, int(round(CONTROL_DT / model.opt.timestep)))
    traj: list[FloatArray] = []
    tcp_path: list[FloatArray] = []
    next_frame = 0.0
    collided = False
    correcting = False  # a correction is running (its path counted apart)
    tcp_correcting: list[bool] = []

    def step_once(q_cmd: FloatArray, g_cmd: float) -> None:
        nonlocal next_frame, collided
        data.ctrl[arm_act] = q_cmd
        data.ctrl[finger_act] = g_cmd
        for _ in range(steps_per_ctrl):
            mujoco.mj_step(model, data)
        traj.append(np.concatenate([[data.time], q_cmd, [2 * g_cmd]]))
        tcp_path.append(data.site("tcp").xpos.copy())
        tcp_correcting.append(correcting)
        if not collided:
            for c in data.contact[: data.ncon]:
                pair = {int(c.geom1), int(c.geom2)}
                if table_id in pair and pair & robot_geoms:
                    collided = True
                    events.append({"t": float(data.time), "event": "arm-table collision"})
                    break
        if video is not None and data.time >= next_frame:
            video(model, data)
            next_frame += 1 / 30

    for _ in range(int(0.3 / CONTROL_DT)):  # settle
        step_once(joint_paths[0][1][0], phases[0].gripper)

    def run_phase(ph: Phase, tt: FloatArray, q: FloatArray) -> None:
        start = {"t": float(data.time), "event": f"start {ph.name}", "object": ph.object}
        if ph.generated is not None:
            start["generated"] = ph.generated
        events.append(start)
        if ph.clamped or ph.shortened_m:
            events.append(
                {
                    "t": float(data.time),
                    "event": "clamped to reach",
                    "step": ph.step,
                    "phase": ph.name,
                    "object": ph.object,
                    "poses": ph.clamped,
                    "moved_m": ph.clamped_m,
                    "shortened_m": ph.shortened_m,
                }
            )
        if tt[-1] > 0:
            grid = np.arange(0.0, tt[-1] + 1e-9, CONTROL_DT)
            q_ref = np.stack([np.interp(grid, tt, q[:, j]) for j in range(q.shape[1])], axis=1)
            # Clearance is measured where it is required (see clearance.keep_clear): with the
            # TCP farther than the phase's zones from where its motion starts and ends.
            least = np.inf
            for k, qc in enumerate(q_ref):
                step_once(qc, ph.gripper)
                if ph.obstacles and k % 2 == 0:  # 50 Hz: the TCP moves < 5 mm in between
                    p = data.site("tcp").xpos
                    if (
                        np.linalg.norm(p - ph.T[0, :3, 3]) >= ph.start_zone_m
                        and np.linalg.norm(p - ph.T[-1, :3, 3]) >= ph.end_zone_m
                    ):
                        least = min(least, clearance_now(ph))
            if ph.obstacles and np.isfinite(least):
                events.append(
                    {
                        "t": float(data.time),
                        "event": "clearance",
                        "phase": ph.name,
                        "object": ph.object,
                        "least_m": round(float(least), 5),
                        "planned_m": ph.planned_clearance_m,
                    }
                )
        if ph.wait_for != "none":
            t0 = data.time
            stable = 0
            while data.time - t0 < 3.0:
                step_once(q[-1], ph.gripper)
                v = np.abs(data.qvel[finger_dof])
                stable = stable + 1 if np.all(v < 0.002) else 0
                if stable >= int(0.15 / CONTROL_DT):
                    break
            events.append(
                {
                    "t": float(data.time),
                    "event": f"{ph.wait_for} secure" if stable else f"{ph.wait_for} timeout",
                    "waited_s": float(data.time - t0),
                    "object": ph.object,
                }
            )

    def marker_pose(m: int) -> FloatArray:
        """The upright marker pose of simulated cube ``m`` (what a camera would see)."""
        body = data.body(f"cube{m}")
        R = body.xmat.reshape(3, 3)
        axis = int(np.argmax(np.abs(R[2])))
        up = R[:, axis] * np.sign(R[2, axis])
        heading = R[:, (axis + 1) % 3]
        return transform_from_Rp(
            rot_z(float(np.arctan2(heading[1], heading[0]))), body.xpos + CUBE_HALF_M * up
        )

    def tcp_now() -> FloatArray:
        return transform_from_Rp(data.site("tcp").xmat.reshape(3, 3), data.site("tcp").xpos)

    def run_path(
        name: str,
        path: tuple[FloatArray, FloatArray],
        gripper: float,
        obj: int | None,
        wait: Literal["none", "grasp", "release"] = "none",
    ) -> None:
        """Plan and run a correction from where the robot is now."""
        nonlocal correcting
        tt, TT = path
        from_here(TT[0])
        q = ik.solve_path(TT, f"{mode} {name}", tt)
        correcting = True
        try:
            run_phase(Phase(name, tt, TT, gripper, wait, obj), _retime(q, tt, vmax, amax), q)
        finally:
            correcting = False

    def from_here(T0: FloatArray) -> None:
        """The IK starts from the arm as it is, on the gripper branch it is on at ``T0``
        (a half turn of the wrist would swing the fingers through the cubes)."""
        ik.set_arm(data.qpos[arm_qpos].copy())
        ik.flipped = _symmetric_choice(T0, tcp_now()[:3, :3]) is not T0

    def reach_problem(name: str, path: tuple[FloatArray, FloatArray], ph: Phase) -> str | None:
        """Why a correction of ``ph`` cannot be made, or None: its way there pulled into
        reach (in place), the part at the object reachable."""
        tt, TT = path
        trial = Phase(ph.name, tt, TT, ph.gripper, object=ph.object, step=ph.step)
        try:
            fit_to_reach([trial], scene.base_xyz[:2])  # type: ignore[index]
            from_here(trial.T[0])
            ik.solve_path(trial.T, f"{mode} {name}", tt)
        except UnreachableError as exc:
            return str(exc)
        TT[...] = trial.T
        return None

    def in_reach(name: str, path: tuple[FloatArray, FloatArray], ph: Phase) -> bool:
        """Whether a correction of ``ph`` can be made; an event says why not."""
        why = reach_problem(name, path, ph)
        if why is not None:
            note("correction out of reach", ph.object, correction=name, reason=why)
        return why is None

    def settle(seconds: float, gripper: float) -> None:
        hold = data.qpos[arm_qpos].copy()
        for _ in range(int(seconds / CONTROL_DT)):
            step_once(hold, gripper)

    def others(obj: int) -> dict[int, FloatArray]:
        return {m: marker_pose(m) for m in cubes if m != obj}

    def note(event: str, obj: int | None, **fields: Any) -> None:
        events.append({"t": float(data.time), "event": event, "object": obj, **fields})

    def correct_push(ph: Phase) -> bool:
        """A push that left its cube more than PUSH_TOL_M off is pushed again."""
        assert ph.goal is not None and ph.object is not None
        settle(0.3, ph.gripper)
        corrections = 0
        for attempt in range(1, MAX_CORRECTIONS + 1):
            now = marker_pose(ph.object)
            error = float(np.linalg.norm(now[:2, 3] - ph.goal[:2, 3]))
            path = push_path(tcp_now(), now, ph.goal, others(ph.object), ph.object)
            if error <= PUSH_TOL_M or path is None:
                break
            name = f"corrective push {attempt}"
            blocked = push_blocked(path[1], others(ph.object))
            why = None if blocked is not None else reach_problem(name, path, ph)
            if blocked is not None or why is not None:
                # A run-up of 1.2 cm instead of 4 (a cube, or the arm's reach, behind it).
                short = push_path(
                    tcp_now(), now, ph.goal, others(ph.object), ph.object, PUSH_SHORT_RUN_UP_M
                )
                if (
                    short is not None
                    and push_blocked(short[1], others(ph.object)) is None
                    and reach_problem(name, short, ph) is None
                ):
                    path, blocked, why = short, None, None
            if blocked is not None:
                note(
                    "correction blocked",
                    ph.object,
                    correction=name,
                    reason=f"it would touch cube {blocked[0]}"
                    if blocked[1] <= 0
                    else f"it would pass {1000 * blocked[1]:.0f} mm from cube {blocked[0]}",
                    error_m=round(error, 5),
                )
                break
            if why is not None:
                note("correction out of reach", ph.object, correction=name, reason=why)
                break
            note("corrective push", ph.object, attempt=attempt, error_m=round(error, 5))
            run_path(name, path, ph.gripper, ph.object)
            settle(0.3, ph.gripper)
            corrections += 1
        error = float(np.linalg.norm(marker_pose(ph.object)[:2, 3] - ph.goal[:2, 3]))
        note("push result", ph.object, error_m=round(error, 5), corrections=corrections)
        return corrections > 0

    def grasp_missed(ph: Phase) -> str | None:
        """Why the grasp just made does not hold its cube, or None."""
        assert ph.object is not None
        opening = float(np.sum(data.qpos[finger_qpos]))
        if opening < GRASP_MIN_OPENING_M:
            return f"the fingers closed on nothing ({1000 * opening:.0f} mm apart)"
        off = float(np.linalg.norm(data.body(f"cube{ph.object}").xpos[:2] - tcp_now()[:2, 3]))
        if off > GRASP_MAX_OFFSET_M:
            return f"the cube is {1000 * off:.0f} mm off the fingers' centre"
        return None

    def retry_grasp(ph: Phase) -> bool:
        """A grasp that does not hold is made again on the cube where it is now."""
        assert ph.goal is not None and ph.object is not None
        in_cube = invert_transform(ph.goal) @ ph.T[-1]  # the grasp in the cube's frame
        retries = 0
        for attempt in range(1, MAX_CORRECTIONS + 1):
            why = grasp_missed(ph)
            if why is None:
                break
            here = tcp_now()
            up = _lifted(here, PRE_GRASP_M)
            grasp = marker_pose(ph.object) @ in_cube
            above = _lifted(grasp, PRE_GRASP_M)
            approach = _chain(
                _p2p(here, up, 0.6),
                _transit(up, above, others(ph.object), {ph.object}, holding=False),
                _p2p(above, grasp, _p2p_speed(above, grasp, speed=0.08)),
            )
            if not in_reach("regrasp approach", approach, ph):
                break
            note("grasp retry", ph.object, attempt=attempt, reason=why)
            run_path("regrasp open", (np.zeros(1), tcp_now()[None]), OPEN_M, ph.object, "release")
            run_path("regrasp approach", approach, OPEN_M, ph.object)
            run_path("regrasp", (np.zeros(1), grasp[None]), CLOSED_M, ph.object, "grasp")
            retries += 1
        return retries > 0

    steps: list[dict[str, Any]] = []
    step_ends: list[tuple[int, int]] = []  # (last phase of a step, tcp_path index at its end)

    def record_step(k: int, at: int) -> None:
        """What step ``phases[k].step`` (its last phase ``k``) ran and how near the TCP came
        to where the plan ends it: the closest in the 0.5 s after its commands end (the arm's
        servos lag a moving command by millimetres)."""
        ph = phases[k]
        own = [p for p in phases if p.step == ph.step]
        runs = [p for p in own if p.motion is not None]
        errors = [p.generated_end_error_m for p in runs if p.generated_end_error_m is not None]
        window = np.array(tcp_path[at : at + int(0.5 / CONTROL_DT) + 1])
        end = float(np.min(np.linalg.norm(window - ph.T[-1, :3, 3], axis=1)))
        steps.append(
            {
                "step": ph.step,
                "what": ph.what,
                "motion": ", ".join(dict.fromkeys(p.motion for p in runs if p.motion)) or None,
                "motion_note": "; ".join(p.motion_note for p in runs if p.motion_note) or None,
                "generated_end_error_m": round(max(errors), 5) if errors else None,
                "end_error_m": round(end, 5),
                "reached": end <= STEP_TOL_M,
            }
        )

    i = 0
    while i < len(phases):
        ph, (tt, q) = phases[i], joint_paths[i]
        run_phase(ph, tt, q)
        corrected = False
        if ph.goal is not None and ph.name == "push":
            corrected = correct_push(ph)
        elif ph.goal is not None and ph.wait_for == "grasp":
            corrected = retry_grasp(ph)
        if corrected and i + 1 < len(phases):
            # Back onto the plan: to where the next phase starts, then the rest of the plan
            # solved again from there (the robot is not where the plan left it).
            here, there = tcp_now(), phases[i + 1].T[0]
            cubes_now = {m: marker_pose(m) for m in cubes}
            holding = ph.wait_for == "grasp"
            skip = {ph.object} if holding else set()
            back = _transit(here, there, cubes_now, skip, holding=holding)  # round, not through
            run_path("back to the plan", back, ph.gripper, ph.object)
            from_here(phases[i + 1].T[0])
            for j in range(i + 1, len(phases)):
                qj = ik.solve_path(phases[j].T, f"{mode} {phases[j].name}", phases[j].t)
                joint_paths[j] = (_retime(qj, phases[j].t, vmax, amax), qj)
        if ph.step is not None and (i + 1 == len(phases) or phases[i + 1].step != ph.step):
            step_ends.append((i, len(tcp_path) - 1))
        i += 1
    for _ in range(int(0.5 / CONTROL_DT)):  # let everything come to rest
        step_once(joint_paths[-1][1][-1], phases[-1].gripper)
    for k, at in step_ends:
        record_step(k, at)

    # -- checks -----------------------------------------------------------------
    objects: dict[str, dict[str, Any]] = {}
    success = not collided and all(st["reached"] for st in steps)
    for marker in cubes:
        body = data.body(f"cube{marker}")
        R = body.xmat.reshape(3, 3)
        up = R[:, int(np.argmax(np.abs(R[2])))] * np.sign(R[2, int(np.argmax(np.abs(R[2])))])
        final_marker = body.xpos + CUBE_HALF_M * up
        exp = np.asarray(expected[marker])
        err = float(np.linalg.norm(final_marker - exp))
        objects[str(marker)] = {
            "final_position": final_marker.round(5).tolist(),
            "expected_position": np.round(exp, 5).tolist(),
            "error_m": err,
        }
        if not err <= SUCCESS_TOL_M:
            success = False
        if body.xpos[2] < -0.01:
            events.append(
                {"t": float(data.time), "event": "dropped off the table", "object": marker}
            )
            success = False
    tcp = np.array(tcp_path)
    pieces = np.linalg.norm(np.diff(tcp, axis=0), axis=1) if len(tcp) > 1 else np.zeros(0)
    path_length = float(np.sum(pieces))
    correction_path = float(np.sum(pieces[np.array(tcp_correcting[1:], dtype=bool)]))
    events.insert(
        0,
        {
            "t": 0.0,
            "event": "robot base",
            "base_xyz": list(scene.base_xyz or ()),
            "base_yaw_deg": float(np.degrees(scene.base_yaw)),
        },
    )
    return ExecutionResult(
        mode=mode,
        success=success,
        objects=objects,
        path_length_m=path_length,
        correction_path_m=correction_path,
        sim_time_s=float(data.time),
        wall_time_s=time.perf_counter() - wall0,
        events=events,
        joint_trajectory=np.array(traj),
        steps=steps,
    )


def _initial_from_demonstration(demo: Demonstrated) -> dict[int, FloatArray]:
    out = {}
    for k, m in enumerate(demo.object_ids):
        if np.all(np.isfinite(demo.p_ref_obj[0, k])):
            out[int(m)] = transform_from_pq(demo.p_ref_obj[0, k], demo.q_ref_obj[0, k])
    return out


def _at_rest(p: FloatArray) -> FloatArray:
    """A cube's marker position at the end of a demonstration, its height the nearest a cube
    can rest at (on the table, or on one, two ... cubes): the camera's height of a cube
    stacked and hidden under the hand was 2 cm off (harsh noise at 4 Hz, seed 488001)."""
    top = 2 * CUBE_HALF_M
    level = max(0.0, float(np.round((p[2] - top) / top))) if np.isfinite(p[2]) else 0.0
    return np.array([p[0], p[1], top * (1.0 + level)]) if np.isfinite(p[2]) else p


def simulate_demonstration(
    demo: Demonstrated,
    program: Program | None,
    *,
    motions: MotionSource | None = None,
    motion_name: str = "planner",
    scene: SceneConfig | None = None,
    video: Any = None,
) -> ExecutionResult:
    """A demonstration reproduced on the simulated arm: its task ``program`` (segmented
    execution, ``motions`` for its travels) or, with None, the demonstrated TCP path
    (replay).

    Success means every object ends within 2 cm of where the demonstration left it (at the
    nearest height a cube rests at: :func:`_at_rest`).
    """
    expected = {int(m): _at_rest(demo.p_ref_obj[-1, k]) for k, m in enumerate(demo.object_ids)}
    if program is None:
        return execute(
            _initial_from_demonstration(demo),
            plan_replay(demo),
            mode="replay",
            expected=expected,
            scene=scene,
            video=video,
        )
    phases, scene = _plan_with(program, motions, scene, CLEARANCE_M, motion_name)
    return execute(
        program.objects,
        phases,
        mode="segmented" if motions is None else f"segmented ({motion_name} motions)",
        expected=expected,
        scene=scene,
        video=video,
    )


def simulate_program(
    program: Program,
    *,
    scene: SceneConfig | None = None,
    video: Any = None,
    motions: MotionSource | None = None,
    motion_name: str = "planner",
    clearance_m: float | None = CLEARANCE_M,
) -> ExecutionResult:
    """Execute a task program; success: every object within 2 cm of where the program leaves it.

    ``motions``: generated motions for the travels (see :func:`plan_program`), named
    ``motion_name`` in the result's mode.
    """
    expected = {k: T[:3, 3] for k, T in program.final_poses().items()}
    phases, scene = _plan_with(program, motions, scene, clearance_m, motion_name)
    return execute(
        program.objects,
        phases,
        mode="program" if motions is None else f"program ({motion_name} motions)",
        expected=expected,
        scene=scene,
        video=video,
    )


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


__all__ = [
    "ExecutionResult",
    "MotionSource",
    "Phase",
    "execute",
    "execution_schema",
    "matrix_from_quat",
    "plan_program",
    "plan_replay",
    "simulate_demonstration",
    "simulate_program",
    "write_execution",
]
