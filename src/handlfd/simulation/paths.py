"""TCP paths the executor is made of: point-to-point motions, transits over cubes, pushes,
the gripper's geometry against the cubes, generated rises made safe."""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
from numpy.typing import NDArray

from handlfd.geometry import (
    rot_z,
    rotation_from_zy,
    transform_from_Rp,
)
from handlfd.simulation.scene import (
    CUBE_HALF_M,
)

FloatArray = NDArray[np.float64]


OPEN_M = 0.05  # each finger: 10 cm opening


CLOSED_M = 0.0  # commanded into the object: the force limit does the holding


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
    yaw = face_heading(float(np.arctan2(x[1], x[0])))
    return grasp_in_cube(yaw, float(np.clip(T_obj_tcp[2, 3], -0.035, -0.015)))


def face_heading(yaw: float) -> float:
    """The heading [rad, in a cube's frame] of the faces nearest ``yaw``: a quarter turn."""
    return float(np.round(yaw / (np.pi / 2)) * (np.pi / 2))


def grasp_in_cube(yaw: float, depth: float) -> FloatArray:
    """The TCP pose (4, 4) in a cube's marker frame that grasps it from above: the TCP on
    the cube's vertical axis ``depth`` [m, negative] below the marker, its approach axis
    straight down, its x axis at ``yaw`` [rad] in the cube's frame."""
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


#: The palm's turns [rad] from across the push, in the order tried: with a face of the
#: closed fingers square to the push, then with their edge on its line (the fingers reach
#: :func:`_fingers_ahead_m` farther ahead; meeting the cube off its line, they would turn it).
PALM_TURNS = (0.0, np.pi / 2, np.pi / 4, 3 * np.pi / 4)
#: Half the width [m] of the closed fingers' square.
FINGERS_HALF_M = 0.012


def _fingers_ahead_m(turn: Any) -> Any:
    """How much farther ahead [m] the closed fingers reach, turned ``turn`` [rad, or an
    array of them] from square to the push (up to their half diagonal, 5 mm more, turned
    45 degrees)."""
    return FINGERS_HALF_M * (np.abs(np.cos(turn)) + np.abs(np.sin(turn)) - 1.0)


def behind_contact_m(T: FloatArray, T0: FloatArray, T1: FloatArray) -> FloatArray:
    """How far [m] behind where the fingers meet the cube (along the push from marker pose
    ``T0`` to ``T1``) each TCP pose (n, 4, 4) is, its palm's turn from across the push
    taken in (:func:`_fingers_ahead_m`); negative: past it."""
    d = np.append(T1[:2, 3] - T0[:2, 3], 0.0)
    d /= max(float(np.linalg.norm(d)), 1e-9)
    # The palm's turn: its y axis (across the palm) against the push's across direction.
    y = T[:, :3, 1]
    turn = np.arctan2(y @ d, y @ np.cross([0.0, 0.0, 1.0], d))
    contact = T0[:3, 3] - d * _push_contact_m(T0, d)
    return np.asarray((contact - T[:, :3, 3]) @ d - _fingers_ahead_m(turn), dtype=np.float64)


def at_push_height(T: FloatArray) -> NDArray[np.bool_]:
    """Which TCP poses (n, 4, 4) of a push path are at pushing height (down at the cube)."""
    return np.asarray(T[:, 2, 3] <= PUSH_HEIGHT_M + 1e-6)


def push_run_up_m(T: FloatArray, T0: FloatArray, T1: FloatArray) -> float:
    """How far behind where the fingers meet the cube a push path (n, 4, 4) comes down."""
    low = at_push_height(T)
    return float(behind_contact_m(T[low], T0, T1).max()) if low.any() else 0.0


#: How long [s] a push holds its end before backing off: against the cube the arm lagged
#: its commands by 2 mm at the end (and the cube was as much short); held, by 1 mm.
PUSH_HOLD_S = 0.3


def _push_aim_m(contact_m: float) -> float:
    """How far behind the goal the TCP ends a push that met its cube ``contact_m`` behind
    its centre (:func:`_push_contact_m`): halfway between that and where a face square to
    the push is met. Met at its corner, a turned cube turns towards the fingers as
    it goes, so its footprint along the push shrinks: ended at the contact distance, cubes
    turned 10-40 degrees fell 4-9 mm short; at the face one, a cube that does not turn (45
    degrees, balanced on its corner) would go on up to 12 mm past."""
    return 0.5 * (contact_m + PUSH_CONTACT_M)


#: How far [deg] a push may lean the fingers towards the robot base, in turn, where it is
#: out of the arm's inner reach upright: the wrist 0.276 m behind the TCP moves out by
#: 24-71 mm (the arm reaches no nearer its base than 0.44 m from joint 2).
PUSH_LEANS_DEG = (5.0, 10.0, 15.0)


def leaned_towards(base_xy: FloatArray, at_xy: FloatArray, deg: float) -> FloatArray:
    """The rotation (3, 3) that leans a downward approach axis ``deg`` towards the robot
    base at ``base_xy`` from a TCP at ``at_xy``: the wrist behind the TCP on that axis
    moves away from the base, the TCP stays."""
    u = np.append(np.asarray(base_xy, dtype=np.float64) - np.asarray(at_xy)[:2], 0.0)
    u /= max(float(np.linalg.norm(u)), 1e-9)
    k = np.cross(u, [0.0, 0.0, 1.0])  # the axis: the approach axis (-z) turns towards u
    a = np.radians(deg)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(a) * K + (1.0 - np.cos(a)) * (K @ K)


def push_path(
    current: FloatArray,
    T0: FloatArray,
    T1: FloatArray,
    poses: dict[int, FloatArray],
    obj: int,
    run_up_m: float = 0.04,
    lean: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray] | None:
    """The TCP path (t, T) that pushes cube ``obj`` from its marker pose ``T0`` to ``T1``:
    over to ``run_up_m`` behind it (:data:`PUSH_SHORT_RUN_UP_M` where the palm would clip a
    tall neighbour at every turn otherwise), down, onto its face, along the displacement, held there
    (:data:`PUSH_HOLD_S`), and back off it (three quarters of the run-up).

    Closed vertical fingers with their flat side facing the push, in contact with the cube
    where its footprint in the pose ``T0`` reaches along the push (a face square to it, up
    to a corner for a cube turned 45 degrees: 12 mm farther back). Pushed as if square, a
    cube turned 45 degrees went on 1 cm past its goal, and back 1 cm past it on each
    correction; met at its corner, a turned cube turns towards the fingers and fell short
    by up to 1 cm: the push ends halfway between the corner's and a face's contact distance
    (:func:`_push_aim_m`), and a correction (:data:`PUSH_TOL_M`) makes up the rest. The
    palm turned (:data:`PALM_TURNS`) where across the push it would clip a tall neighbour.
    ``lean``: a rotation (3, 3) applied to the fingers' orientation at the cube
    (:func:`leaned_towards`), None: upright. None when there is nothing to push (under 5 mm).
    """
    p0, p1 = T0[:3, 3], T1[:3, 3]
    if np.linalg.norm(p1[:2] - p0[:2]) <= 0.005:
        return None
    d = np.append((p1[:2] - p0[:2]) / np.linalg.norm(p1[:2] - p0[:2]), 0.0)
    contact_m = _push_contact_m(T0, d)
    aim_m = _push_aim_m(contact_m)
    R_across = rotation_from_zy(np.array([0.0, 0.0, -1.0]), np.cross([0.0, 0.0, 1.0], d))
    # The closed fingers are square; the palm is long. The palm across the push unless it
    # would clip a tall neighbour (a stack beside the path): then the first turn of
    # PALM_TURNS that clears it, with this run-up, else with the short one; or the one
    # that keeps the farthest from it.
    tall = [T for k, T in poses.items() if k != obj and T[2, 3] > PALM_LOW_M]
    best = None
    run_ups = dict.fromkeys((run_up_m, PUSH_SHORT_RUN_UP_M))  # each once, in order
    for run_up, turn in itertools.product(run_ups, PALM_TURNS):
        R, extra = R_across @ rot_z(turn), _fingers_ahead_m(turn)
        track = [p0[:2] - d[:2] * (contact_m + extra + run_up), p1[:2] - d[:2] * (aim_m + extra)]
        gap = _palm_clearance(R, track, tall)
        if best is None or gap > best[0]:
            best = (gap, R, extra, run_up)
        if gap >= PALM_CLEARANCE_M:
            break
    assert best is not None
    _, R, extra, run_up_m = best
    contact_m, aim_m = contact_m + extra, aim_m + extra
    if lean is not None:
        R = lean @ R

    def pose_at(xy: FloatArray) -> FloatArray:
        return transform_from_Rp(R, np.array([xy[0], xy[1], PUSH_HEIGHT_M]))

    start = pose_at(p0[:2] - d[:2] * (contact_m + run_up_m))
    contact = pose_at(p0[:2] - d[:2] * contact_m)
    finish = pose_at(p1[:2] - d[:2] * aim_m)
    leave = pose_at(p1[:2] - d[:2] * (aim_m + 0.75 * run_up_m))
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
        _p2p(finish, finish, PUSH_HOLD_S),  # against the cube the arm lags: it catches up
        _p2p(finish, leave, 0.5),
    )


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


#: Palm half extents [m] across and along the finger axis (gripper.xml) and how far it is
#: above the TCP; a cube whose top (its pose: the marker) is above PALM_LOW_M reaches the
#: palm while pushing (a stack of two does, a cube on the table does not).
PALM_HALF_M = (0.03, 0.075)


PALM_LOW_M = PUSH_HEIGHT_M + 0.04 - 0.005


PALM_CLEARANCE_M = 0.015


def _palm_clearance(R: FloatArray, track: list[FloatArray], cubes: list[FloatArray]) -> float:
    """Smallest gap [m] between the palm swept along ``track`` and cubes at marker poses
    ``cubes``."""
    if not cubes:
        return np.inf
    a, b = track
    return min(_palm_gap(R, a + s * (b - a), T) for s in np.linspace(0.0, 1.0, 11) for T in cubes)


def _palm_gap(R: FloatArray, xy: FloatArray, T_cube: FloatArray) -> float:
    """The gap [m] between the palm, turned ``R``, over ``xy`` and the footprint of the cube
    at marker pose ``T_cube``, turned as the cube is: the largest separation along the four
    sides' normals (the gap itself where a side faces the other rectangle, less where two
    corners are nearest; negative where they overlap). A cube turned against the palm
    reaches up to its half diagonal towards it (bench seed 1388101: the palm, 7 mm clear of
    a stacked cube as if the cube were square to it, knocked it off its stack)."""
    cube_axes = _footprint_axes(T_cube)
    palm_axes = R[:2, :2].T  # rows: the palm's across and along directions
    d = T_cube[:2, 3] - xy
    normals = np.concatenate([palm_axes, cube_axes])
    reach_palm = np.abs(normals @ palm_axes.T) @ np.asarray(PALM_HALF_M)
    reach_cube = np.abs(normals @ cube_axes.T).sum(axis=1) * CUBE_HALF_M
    return float(np.max(np.abs(normals @ d) - reach_palm - reach_cube))


#: The closed fingers reach this far [m] from the TCP axis (half their 2.4 cm square's
#: diagonal) and 1.5 cm below the TCP; the palm's underside is 6.5 cm above it.
FINGERS_REACH_M = FINGERS_HALF_M * np.sqrt(2)


FINGERTIPS_BELOW_TCP_M = 0.015


PALM_ABOVE_TCP_M = 0.065


#: The run-up [m] of a push whose usual 4 cm would bring the fingers onto another cube, or
#: out of the arm's reach.
PUSH_SHORT_RUN_UP_M = 0.004


#: A push again after a push is not made where it would come this close [m] to another cube.
PUSH_AGAIN_CLEAR_M = 0.004


def footprint_gap(xy: FloatArray, T_cube: FloatArray) -> float:
    """How far [m] the point ``xy`` is from the 6 cm footprint of the cube at marker pose
    ``T_cube`` (0 inside it)."""
    local = _footprint_axes(T_cube) @ (xy - T_cube[:2, 3])
    return float(np.hypot(*np.maximum(np.abs(local) - CUBE_HALF_M, 0.0)))


def _footprint_axes(T_cube: FloatArray) -> FloatArray:
    """The directions (rows, 2 x 2) of the sides of the footprint of a cube at marker pose
    ``T_cube`` (its yaw)."""
    yaw = np.arctan2(T_cube[1, 0], T_cube[0, 0])
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, s], [-s, c]])


def push_blocked(T: FloatArray, others: dict[int, FloatArray]) -> tuple[int, float] | None:
    """The first cube (marker id, gap [m]) that the closed fingers or the palm along the TCP
    path ``T`` (n, 4, 4) would come within PUSH_AGAIN_CLEAR_M of, or None. Cubes are their
    6 cm footprints at their marker poses (top faces); the fingers a 2.4 cm square, the
    palm its 6 x 15 cm footprint above them on the approach axis (a leaned push moves it
    aside). The path's first poses straight above its start (where the robot is) are not
    checked."""
    moved = np.linalg.norm(T[:, :2, 3] - T[0, :2, 3], axis=1) > 0.01
    for Tk in T[int(np.argmax(moved)) :] if moved.any() else T[:0]:
        xy, z = Tk[:2, 3], Tk[2, 3]
        palm = Tk[:3, 3] - PALM_ABOVE_TCP_M * Tk[:3, 2]  # the approach axis points down
        for k, Tc in others.items():
            top = Tc[2, 3]
            if z - FINGERTIPS_BELOW_TCP_M < top:
                gap = footprint_gap(xy, Tc) - FINGERS_REACH_M
                if gap < PUSH_AGAIN_CLEAR_M:
                    return k, gap
            if palm[2] < top:
                gap = _palm_gap(Tk[:3, :3], palm[:2], Tc)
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
