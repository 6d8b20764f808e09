"""The reference frame: the camera pose in the table frame (thesis 3.4.1).

Three ways to find it, the best one the recording allows (``kind``):

``marker0``
    Marker 0 lies still on the table for the whole recording, so every
    observation of it is a measurement of the same pose ``T_cam_ref``. The
    estimate is the rotation average and the mean position of the inliers, after
    rejecting orientation outliers (planar-marker flips) and position outliers.
``table_plane``
    Marker 0 is never seen but object markers are: their faces lie flat on
    cubes that stand on the table, so their z axes give the table's normal and
    the lowest of them stands one object height (:data:`OBJECT_HEIGHT_M`) above it.
    The origin lies under the objects' centroid, x is the camera's x laid flat.
``camera``
    No marker at all (a hand-only recording): the camera frame, turned so that
    z points up (``camera_up``, from ``meta.json`` when the source knows it, else
    the optical convention's -y of a level camera) with z = 0 at the lowest
    height the hand reaches (where it touches the table or what stands on it).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from handlfd.errors import RecordingError
from handlfd.geometry import invert_transform, matrix_from_quat, transform_from_pq
from handlfd.processing.rotations import quat_angle, robust_average_quat
from handlfd.processing.running import median, percentile
from handlfd.recording import Recording
from handlfd.recording.format import OBJECT_MARKERS, REFERENCE_MARKER

FloatArray = NDArray[np.float64]

ReferenceKind = Literal["marker0", "table_plane", "camera"]

#: Height [m] of an object's marker above the table (the recording format's 6 cm cubes).
OBJECT_HEIGHT_M = 0.06
#: "Up" of a level camera in the OpenCV optical frame (x right, y down, z forward).
LEVEL_CAMERA_UP = (0.0, -1.0, 0.0)


@dataclass(frozen=True)
class ReferenceEstimate:
    """The estimated camera pose, how it was found, and how well its evidence agreed."""

    T_ref_cam: FloatArray
    n_observations: int
    n_outliers: int
    position_spread_m: float  # robust std of the inlier positions
    rotation_spread_deg: float  # median angle of the inliers from the mean
    kind: ReferenceKind = "marker0"
    note: str | None = None
    """One sentence for the user when the frame is not marker 0's."""

    @property
    def T_cam_ref(self) -> FloatArray:
        return invert_transform(self.T_ref_cam)

    def as_dict(self) -> dict[str, object]:
        return {
            "kind": self.kind,
            "note": self.note,
            "T_ref_cam": self.T_ref_cam.tolist(),
            "observations": self.n_observations,
            "outliers": self.n_outliers,
            "position_spread_m": self.position_spread_m,
            "rotation_spread_deg": self.rotation_spread_deg,
        }


def estimate_reference(
    rec: Recording,
    *,
    position_threshold_m: float = 0.01,
    camera_up: FloatArray | None = None,
) -> ReferenceEstimate:
    """Estimate ``T_ref_cam``: from marker 0, else the table plane, else the camera frame.

    Parameters
    ----------
    camera_up : ndarray, shape (3,), optional
        The up direction in the camera frame for a recording without markers;
        default: ``meta.json``'s ``camera_up``, else -y (a level camera).

    Raises
    ------
    RecordingError
        When ``camera_up`` (or the one in ``meta.json``) is not a direction.
    """
    seen = rec.frame_seen[:, REFERENCE_MARKER]
    if seen.any():
        return _from_marker0(rec, seen, position_threshold_m)
    if rec.frame_seen[:, list(OBJECT_MARKERS)].any():
        return _from_table_plane(rec)
    return _from_camera(rec, camera_up)


def _from_marker0(
    rec: Recording, seen: NDArray[np.bool_], position_threshold_m: float
) -> ReferenceEstimate:
    p = rec.frame_p[seen, REFERENCE_MARKER]
    q = rec.frame_q[seen, REFERENCE_MARKER]
    q_mean, rot_ok = robust_average_quat(q)
    med = median(p[rot_ok], axis=0)
    d = np.linalg.norm(p - med, axis=1)
    mad = float(median(d[rot_ok]))
    pos_ok = d <= max(position_threshold_m, 3.0 * mad / 0.6745)
    inlier = rot_ok & pos_ok
    if not inlier.any():
        inlier = rot_ok
    p_mean = p[inlier].mean(axis=0)
    spread = float(1.4826 * median(np.linalg.norm(p[inlier] - p_mean, axis=1)))
    rot_spread = float(np.degrees(median(quat_angle(q[inlier], q_mean[None]))))
    T_cam_ref = transform_from_pq(p_mean, q_mean)
    return ReferenceEstimate(
        T_ref_cam=invert_transform(T_cam_ref),
        n_observations=int(seen.sum()),
        n_outliers=int((~inlier).sum()),
        position_spread_m=spread,
        rotation_spread_deg=rot_spread,
    )


def _level_frame(up: FloatArray, origin: FloatArray) -> FloatArray:
    """``T_cam_ref`` with z along ``up`` (camera frame), x the camera's x laid flat."""
    z = up / np.linalg.norm(up)
    x = np.array([1.0, 0.0, 0.0]) - z[0] * z
    if np.linalg.norm(x) < 0.3:  # the camera's x points (nearly) up: use its z instead
        x = np.array([0.0, 0.0, 1.0]) - z[2] * z
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    T[:3, 3] = origin
    return T


def _from_table_plane(rec: Recording) -> ReferenceEstimate:
    normals, centres, weights, spreads = [], [], [], []
    for m in OBJECT_MARKERS:
        seen = rec.frame_seen[:, m]
        if not seen.any():
            continue
        q_mean, ok = robust_average_quat(rec.frame_q[seen, m])
        normals.append(matrix_from_quat(q_mean)[:, 2])
        centres.append(median(rec.frame_p[seen, m][ok], axis=0))
        weights.append(float(ok.sum()))
        spreads.append(np.degrees(median(quat_angle(rec.frame_q[seen, m], q_mean[None]))))
    n = np.average(np.array(normals), axis=0, weights=np.array(weights))
    n /= np.linalg.norm(n)
    c = np.array(centres)
    table = float(np.min(c @ n)) - OBJECT_HEIGHT_M  # the lowest marker tops a cube
    mid = c.mean(axis=0)
    origin = mid - (float(mid @ n) - table) * n
    T_cam_ref = _level_frame(n, origin)
    ids = [m for m in OBJECT_MARKERS if rec.frame_seen[:, m].any()]
    return ReferenceEstimate(
        T_ref_cam=invert_transform(T_cam_ref),
        n_observations=int(sum(weights)),
        n_outliers=0,
        position_spread_m=0.0,
        rotation_spread_deg=float(median(spreads)),
        kind="table_plane",
        note=(
            "reference marker 0 is never seen: the reference frame is the table plane of the "
            f"object markers ({', '.join(map(str, ids))}; z up from their faces, the table "
            f"{OBJECT_HEIGHT_M * 100:.0f} cm below the lowest); put marker 0 in view for "
            "positions on the table itself."
        ),
    )


def _from_camera(rec: Recording, camera_up: FloatArray | None) -> ReferenceEstimate:
    if camera_up is not None:
        where, how = "the camera_up option", "as given"
    elif "camera_up" in rec.meta:
        camera_up, where, how = rec.meta["camera_up"], "meta.json's camera_up", "from meta.json"
    else:
        camera_up, where, how = LEVEL_CAMERA_UP, "", "-y, a level camera"
    try:
        up = np.asarray(camera_up, dtype=np.float64)
    except (TypeError, ValueError):
        up = np.zeros(0)
    if up.shape != (3,) or not np.all(np.isfinite(up)) or np.linalg.norm(up) < 1e-9:
        raise RecordingError(
            f"{where} must be three numbers giving the up direction in the camera frame "
            f"(e.g. [0, -1, 0]), not {camera_up!r}."
        )
    up = up / np.linalg.norm(up)
    heights = rec.keypoints.reshape(-1, 3) @ up
    heights = heights[np.isfinite(heights)]
    floor = float(percentile(heights, 1)) if heights.size else 0.0
    return ReferenceEstimate(
        T_ref_cam=invert_transform(_level_frame(up, floor * up)),
        n_observations=0,
        n_outliers=0,
        position_spread_m=0.0,
        rotation_spread_deg=0.0,
        kind="camera",
        note=(
            "no marker is ever seen (a hand-only recording): the reference frame is the camera "
            f"frame with z up ({how}) and z = 0 at the lowest the hand reaches; segments name "
            "no object and no robot program can be made from it."
        ),
    )
