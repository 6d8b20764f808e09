"""Obstacle clearance of TCP paths: distances from MuJoCo's collision engine, via-points over.

Objects a motion does not handle are obstacles (thesis 3.7: cubes of the model's size).
The moving part is an envelope of the gripper in the TCP frame (palm and open fingers as
one box, the wrist as a cylinder) and, while carrying, the held cube; distances come from
``mj_geomDistance`` (exact for boxes and cylinders, any orientation). A path that comes
closer than the clearance is lifted over the obstacles: a smooth bump of height added to
the middle of the path (re-planned via-points), its start and goal kept.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from handlfd.geometry import quat_from_matrix

FloatArray = NDArray[np.float64]

CLEARANCE_M = 0.02  # the least distance a generated motion keeps from obstacles [m]
PLAN_MARGIN_M = 0.01  # planned on top of the clearance: the arm lags its path by millimetres
#: The gripper as seen from its TCP (z: approach, y: opening): the palm's footprint
#: (gripper.xml, 3 x 7.5 cm half sizes) from the palm's back (10.5 cm behind the TCP) to the
#: fingertips (1.5 cm beyond), and the wrist behind it.
GRIPPER_BOX = ((0.0, 0.0, -0.045), (0.03, 0.075, 0.06))
WRIST_CYLINDER = ((0.0, 0.0, -0.14), (0.055, 0.035))


def _quat_wxyz(R: FloatArray) -> FloatArray:
    q = quat_from_matrix(R)
    return np.array([q[3], q[0], q[1], q[2]])


class ClearanceModel:
    """Distances from the gripper (and a held cube) at TCP poses to obstacle cubes.

    ``obstacles``: marker poses (4, 4) of the cubes in the way (the marker on the top face);
    ``held_in_tcp``: the held cube's marker pose in the TCP frame, or None;
    ``measured_half_m``: footprint half sizes a locate measured (thesis 3.7), by object.
    """

    def __init__(
        self,
        obstacles: dict[int, FloatArray],
        held_in_tcp: FloatArray | None = None,
        cube_half_m: float = 0.03,
        measured_half_m: dict[int, float] | None = None,
    ) -> None:
        import mujoco

        self.ids = list(obstacles)
        (bp, bs), (cp, cs) = GRIPPER_BOX, WRIST_CYLINDER
        moving = [
            f'<geom type="box" pos="{bp[0]} {bp[1]} {bp[2]}" size="{bs[0]} {bs[1]} {bs[2]}"/>',
            f'<geom type="cylinder" pos="{cp[0]} {cp[1]} {cp[2]}" size="{cs[0]} {cs[1]}"/>',
        ]
        if held_in_tcp is not None:
            c = held_in_tcp[:3, :3] @ np.array([0.0, 0.0, -cube_half_m]) + held_in_tcp[:3, 3]
            q = _quat_wxyz(held_in_tcp[:3, :3])
            moving.append(
                f'<geom type="box" pos="{c[0]} {c[1]} {c[2]}" quat="{q[0]} {q[1]} {q[2]} {q[3]}" '
                f'size="{cube_half_m} {cube_half_m} {cube_half_m}"/>'
            )
        fixed = []
        for k, T in obstacles.items():
            c = T[:3, :3] @ np.array([0.0, 0.0, -cube_half_m]) + T[:3, 3]
            q = _quat_wxyz(T[:3, :3])
            # A footprint a locate measured (never smaller than the cube model).
            w = max(cube_half_m, (measured_half_m or {}).get(k, 0.0))
            fixed.append(
                f'<geom type="box" pos="{c[0]} {c[1]} {c[2]}" quat="{q[0]} {q[1]} {q[2]} {q[3]}" '
                f'size="{w} {w} {cube_half_m}"/>'
            )
        xml = (
            '<mujoco><default><geom contype="0" conaffinity="0"/></default><worldbody>'
            + '<body name="tcp" mocap="true">'
            + "".join(moving)
            + "</body>"
            + "".join(fixed)
            + "</worldbody></mujoco>"
        )
        self._mj = mujoco
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        body = self.model.body("tcp").id
        self.moving = [g for g in range(self.model.ngeom) if self.model.geom_bodyid[g] == body]
        self.fixed = [g for g in range(self.model.ngeom) if self.model.geom_bodyid[g] != body]

    def distances(self, T: FloatArray, distmax: float = 0.2) -> FloatArray:
        """Least signed distance [m] (negative: inside) to any obstacle for each TCP pose
        (n, 4, 4); ``distmax`` if farther."""
        n = T.shape[0]
        out = np.full(n, distmax)
        if not self.ids:
            return out
        mj, m, d = self._mj, self.model, self.data
        quat = np.zeros(4)
        for i in range(n):
            d.mocap_pos[0] = T[i, :3, 3]
            mj.mju_mat2Quat(quat, np.ascontiguousarray(T[i, :3, :3]).ravel())
            d.mocap_quat[0] = quat
            mj.mj_kinematics(m, d)
            out[i] = min(
                mj.mj_geomDistance(m, d, g, h, distmax, None)
                for g in self.moving
                for h in self.fixed
            )
        return out


#: Near its ends a motion leaves or reaches a pose it was given: within this distance [m] of
#: the start (a rise: of the contact it leaves) and of the goal the clearance is not required.
END_ZONE_M = 0.03
#: The most a path is lifted [m]: more means the obstacle sits at its start or goal.
MAX_LIFT_M = 0.25
LEAVE_ZONE_M = 0.07


def claim_weights(p: FloatArray, start_zone: float, end_zone: float) -> FloatArray:
    """0 at the ends of a path of positions (n, 3), 1 once ``start_zone`` / ``end_zone`` [m]
    away from its start and goal; smooth in between."""
    a = np.linalg.norm(p - p[0], axis=1) / max(start_zone, 1e-9)
    b = np.linalg.norm(p - p[-1], axis=1) / max(end_zone, 1e-9)
    s = np.clip(np.minimum(a, b), 0.0, 1.0)
    w = s**3 * (10 - 15 * s + 6 * s**2)
    w[0] = w[-1] = 0.0
    return w


def _densified(T: FloatArray, step_m: float = 0.005) -> tuple[FloatArray, FloatArray]:
    """The path with poses inserted wherever two samples are farther apart than ``step_m``
    (positions on the segment, the orientation of its nearer end; for checking only), and
    where each original sample is in it."""
    gaps = np.linalg.norm(np.diff(T[:, :3, 3], axis=0), axis=1)
    counts = np.maximum(1, np.ceil(gaps / step_m).astype(int))
    where = np.concatenate([[0], np.cumsum(counts)])
    out = [T[:1]]
    for i, k in enumerate(counts):
        s = np.arange(1, k + 1) / k
        piece = np.repeat(T[i + 1][None], k, axis=0)
        piece[s < 0.5] = T[i]
        piece[:, :3, 3] = T[i, :3, 3] + s[:, None] * (T[i + 1, :3, 3] - T[i, :3, 3])
        out.append(piece)
    return np.concatenate(out), where


@dataclass
class ClearPath:
    """A path kept clear of obstacles, and where that is claimed."""

    t: FloatArray
    T: FloatArray
    least_m: float | None  # least clearance where required (None: nowhere)
    start_zone_m: float  # not required this close [m] to the start ...
    end_zone_m: float  # ... and to the goal


def keep_clear(
    t: FloatArray,
    T: FloatArray,
    model: ClearanceModel,
    clearance_m: float = CLEARANCE_M,
    *,
    start_zone: float = END_ZONE_M,
    lift: bool = True,
    iterations: int = 15,
) -> ClearPath:
    """The path (times (n,), poses (n, 4, 4)) lifted where it comes closer than
    ``clearance_m`` to an obstacle.

    Required farther than ``start_zone`` from its start and END_ZONE_M from its goal; an end
    that is itself closer than the clearance (a set-down beside another cube) widens its
    zone to LEAVE_ZONE_M. The lift fades out towards the ends: start and goal stay put.
    ``lift=False``: the path as it is, only its clearance measured.
    """
    from scipy.ndimage import gaussian_filter1d

    original = T
    T, where = _densified(T)  # checked every 5 mm: nothing between samples goes unchecked
    n = T.shape[0]
    ends = model.distances(T[[0, -1]])
    start_zone = max(start_zone, LEAVE_ZONE_M if ends[0] < clearance_m else 0.0)
    end_zone = LEAVE_ZONE_M if ends[1] < clearance_m else END_ZONE_M
    # The lift fades in over half the zones; clearance is required where the lifted path is
    # outside the zones (as the execution measures it, along the TCP's actual path).
    weight = np.maximum(claim_weights(T[:, :3, 3], start_zone / 2, end_zone / 2), 1e-3)
    weight[[0, -1]] = 0.0

    def claimed_on(path: FloatArray) -> NDArray[np.bool_]:
        return claim_weights(path[:, :3, 3], start_zone, end_zone) > 0.999

    want = clearance_m + PLAN_MARGIN_M
    width = max(3, n // 5)
    idx = np.arange(n)
    height = np.zeros(n)
    out = T.copy()
    d = None  # the distances of ``out``
    for _ in range(iterations if lift else 0):
        out = T.copy()
        out[:, 2, 3] += height * weight
        claimed = claimed_on(out)
        d = model.distances(out)
        short = np.where(claimed, want - d, 0.0)
        if not np.any(short > 0):
            break
        # A plateau of the missing height around each short sample, smoothed: a via-point bump.
        need = height + (1.2 * np.maximum(short, 0.0) + 0.003) / np.maximum(weight, 0.3)
        bump = np.zeros(n)
        for j in np.flatnonzero(short > 0):
            bump = np.maximum(bump, need[j] * np.clip(1.5 - np.abs(idx - j) / width, 0.0, 1.0))
        height = np.maximum(height, gaussian_filter1d(bump, sigma=width / 4, mode="nearest"))
        height = np.minimum(height, MAX_LIFT_M)
    if d is None:  # not lifted: only measured
        d = model.distances(out)
    claimed = claimed_on(out)
    least = float(d[claimed].min()) if claimed.any() else None
    # The lift at the given samples (the robot moves straight between them).
    lifted = original.copy()
    lifted[:, 2, 3] = out[where, 2, 3]
    return ClearPath(t, lifted, least, start_zone, end_zone)


def lifted_clear(
    T: FloatArray, model: ClearanceModel, clearance_m: float = CLEARANCE_M
) -> tuple[FloatArray, float]:
    """The whole path (n, 4, 4) raised by the least height that keeps ``clearance_m``
    everywhere (its shape kept, ends included); and its least clearance [m]."""
    dense, where = _densified(T)
    want = clearance_m + PLAN_MARGIN_M
    offset = 0.0
    for _ in range(30):
        probe = dense.copy()
        probe[:, 2, 3] += offset
        least = float(model.distances(probe).min())
        if least >= want or offset >= MAX_LIFT_M:
            break
        offset += max(want - least, 0.003)
    out = T.copy()
    out[:, 2, 3] += offset
    return out, least


__all__ = [
    "CLEARANCE_M",
    "END_ZONE_M",
    "LEAVE_ZONE_M",
    "ClearPath",
    "ClearanceModel",
    "claim_weights",
    "keep_clear",
    "lifted_clear",
]
