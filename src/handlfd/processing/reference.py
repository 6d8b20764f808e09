"""The reference frame: the camera pose estimated robustly from marker 0 (thesis 3.4.1).

Marker 0 lies still on the table for the whole recording, so every
observation of it is a measurement of the same pose ``T_cam_ref``. The
estimate is the rotation average and the mean position of the inliers, after
rejecting orientation outliers (planar-marker flips) and position outliers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from handlfd.errors import RecordingError
from handlfd.geometry import invert_transform, transform_from_pq
from handlfd.processing.rotations import quat_angle, robust_average_quat
from handlfd.recording import Recording
from handlfd.recording.format import FRAME_FILE, REFERENCE_MARKER

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ReferenceEstimate:
    """The estimated camera pose and how well marker 0 agreed with it."""

    T_ref_cam: FloatArray
    n_observations: int
    n_outliers: int
    position_spread_m: float  # robust std of the inlier positions
    rotation_spread_deg: float  # median angle of the inliers from the mean

    @property
    def T_cam_ref(self) -> FloatArray:
        return invert_transform(self.T_ref_cam)

    def as_dict(self) -> dict[str, object]:
        return {
            "T_ref_cam": self.T_ref_cam.tolist(),
            "observations": self.n_observations,
            "outliers": self.n_outliers,
            "position_spread_m": self.position_spread_m,
            "rotation_spread_deg": self.rotation_spread_deg,
        }


def estimate_reference(rec: Recording, *, position_threshold_m: float = 0.01) -> ReferenceEstimate:
    """Estimate ``T_ref_cam`` from all observations of marker 0.

    Raises
    ------
    RecordingError
        When marker 0 is never seen.
    """
    seen = rec.frame_seen[:, REFERENCE_MARKER]
    if not seen.any():
        raise RecordingError(
            f"reference marker 0 is never seen in {FRAME_FILE}; put marker 0 flat on the table "
            "in view of the camera and record again."
        )
    p = rec.frame_p[seen, REFERENCE_MARKER]
    q = rec.frame_q[seen, REFERENCE_MARKER]
    q_mean, rot_ok = robust_average_quat(q)
    med = np.median(p[rot_ok], axis=0)
    d = np.linalg.norm(p - med, axis=1)
    mad = float(np.median(d[rot_ok]))
    pos_ok = d <= max(position_threshold_m, 3.0 * mad / 0.6745)
    inlier = rot_ok & pos_ok
    if not inlier.any():
        inlier = rot_ok
    p_mean = p[inlier].mean(axis=0)
    spread = float(1.4826 * np.median(np.linalg.norm(p[inlier] - p_mean, axis=1)))
    rot_spread = float(np.degrees(np.median(quat_angle(q[inlier], q_mean[None]))))
    T_cam_ref = transform_from_pq(p_mean, q_mean)
    return ReferenceEstimate(
        T_ref_cam=invert_transform(T_cam_ref),
        n_observations=int(seen.sum()),
        n_outliers=int((~inlier).sum()),
        position_spread_m=spread,
        rotation_spread_deg=rot_spread,
    )
