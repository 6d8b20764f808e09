"""The per-sample features of the segmentation (thesis 3.6, ``shared/spec/skills.md``).

Eight features per sample, for the *target object* of that sample (the
object that moves, else the one nearest the TCP), plus the per-object arrays
they come from so that the segmentation can look at any object:

1. ``hand_speed`` [m/s]: TCP speed.
2. ``object_speed`` [m/s]: target object speed, zero below a threshold (3.6.2).
3. ``moving_object`` [id]: the object that moves (speed > 1e-3 m/s on at least
   15 of 20 samples), 0 when none (3.6.1, target object profile).
4. ``fingertip_distance`` [1]: |I - T| rescaled to [0, 1] over the recording.
5. ``proximity`` [m]: distance TCP - target object.
6. ``tcp_rise_fall`` [-1, 0, 1]: sign of the TCP's vertical velocity (dead band 1 cm/s).
7. ``tcp_in_object`` [m]: horizontal distance of the TCP from the target object's
   vertical axis, in the object's own gravity-aligned frame. The thesis read one
   marker axis and assumed the marker's y axis points up; here the object axis
   that points up is found from its orientation, whatever the marker's mounting.
8. ``object_height`` [m]: target object height above the table (marker z).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from handlfd.geometry import matrix_from_quat
from handlfd.processing.running import percentile

FloatArray = NDArray[np.float64]

FEATURE_NAMES = (
    "hand_speed",
    "object_speed",
    "moving_object",
    "fingertip_distance",
    "proximity",
    "tcp_rise_fall",
    "tcp_in_object",
    "object_height",
)
FEATURE_UNITS = {
    "hand_speed": "m/s",
    "object_speed": "m/s",
    "moving_object": "marker id (0: none)",
    "fingertip_distance": "1 (rescaled)",
    "proximity": "m",
    "tcp_rise_fall": "sign",
    "tcp_in_object": "m",
    "object_height": "m",
}

MOVING_SPEED = 1e-3  # m/s (thesis 3.6.1)
MOVING_WINDOW = 20
MOVING_MIN_COUNT = 15
RISE_DEADBAND = 0.01  # m/s


@dataclass(frozen=True)
class Features:
    """Features on the output time base.

    Attributes
    ----------
    values : ndarray, shape (T, 8)
        The eight features of :data:`FEATURE_NAMES` for each sample's target object.
    target_object : ndarray, shape (T,)
        Marker id of the target object used for ``values`` (0 without objects, and then
        the object features are NaN).
    obj_speed : ndarray, shape (T, K)
        Thresholded object speeds [m/s].
    proximity : ndarray, shape (T, K)
        TCP-object distances [m].
    tcp_in_obj : ndarray, shape (T, K, 3)
        TCP in each object's gravity-aligned frame [m] (x, y horizontal, z up).
    obj_height : ndarray, shape (T, K)
        Object heights above the table [m].
    """

    values: FloatArray
    target_object: NDArray[np.int64]
    obj_speed: FloatArray
    proximity: FloatArray
    tcp_in_obj: FloatArray
    obj_height: FloatArray

    @property
    def names(self) -> tuple[str, ...]:
        return FEATURE_NAMES


def _upright_frames(q_obj: FloatArray) -> FloatArray:
    """Rotations (T, K, 3, 3) with z = world up and x along the object's heading."""
    T, K = q_obj.shape[:2]
    out = np.full((T, K, 3, 3), np.nan)
    ok = np.all(np.isfinite(q_obj), axis=-1)
    if not ok.any():
        return out
    R = matrix_from_quat(q_obj[ok])
    # The object axis closest to vertical is its "up"; the next one gives the heading.
    up_idx = np.argmax(np.abs(R[:, 2, :]), axis=1)
    head_idx = (up_idx + 1) % 3
    head = R[np.arange(R.shape[0]), :, head_idx]
    yaw = np.arctan2(head[:, 1], head[:, 0])
    c, s = np.cos(yaw), np.sin(yaw)
    F = np.zeros((R.shape[0], 3, 3))
    F[:, 0, 0], F[:, 0, 1], F[:, 1, 0], F[:, 1, 1], F[:, 2, 2] = c, -s, s, c, 1.0
    out[ok] = F
    return out


def moving_profile(obj_speed_raw: FloatArray, object_ids: NDArray[np.int64]) -> NDArray[np.int64]:
    """The moving object per sample: speed > 1e-3 m/s on >= 15 of the 20 samples around it."""
    T, K = obj_speed_raw.shape
    if K == 0:
        return np.zeros(T, dtype=np.int64)
    fast = np.nan_to_num(obj_speed_raw) > MOVING_SPEED
    kernel = np.ones(MOVING_WINDOW)
    counts = np.stack([np.convolve(fast[:, k], kernel, mode="same") for k in range(K)], axis=1)
    moving = counts >= MOVING_MIN_COUNT
    speed = np.where(moving, np.nan_to_num(obj_speed_raw), -1.0)
    best = np.argmax(speed, axis=1)
    out = np.where(moving.any(axis=1), object_ids[best], 0)
    return out.astype(np.int64)


def compute_features(
    t: FloatArray,
    p_tcp: FloatArray,
    v_tcp: FloatArray,
    aperture: FloatArray,
    object_ids: NDArray[np.int64],
    p_obj: FloatArray,
    q_obj: FloatArray,
    *,
    object_speed_threshold: float = 0.01,
) -> Features:
    """All features from the processed streams (arrays on one uniform time base)."""
    T, K = p_obj.shape[:2]
    dt = float(t[1] - t[0]) if t.size > 1 else 1.0
    hand_speed = np.linalg.norm(v_tcp, axis=1)
    v_obj = np.gradient(p_obj, dt, axis=0) if T > 1 else np.zeros_like(p_obj)
    raw_speed = np.linalg.norm(v_obj, axis=-1)
    obj_speed = np.where(raw_speed < object_speed_threshold, 0.0, raw_speed)
    moving = moving_profile(raw_speed, object_ids)
    rel = p_tcp[:, None, :] - p_obj
    proximity = np.linalg.norm(rel, axis=-1)
    frames = _upright_frames(q_obj)
    tcp_in_obj = np.einsum("tkji,tkj->tki", frames, rel)
    obj_height = p_obj[..., 2]

    a_ok = np.isfinite(aperture)
    lo, hi = percentile(aperture[a_ok], [1, 99]) if a_ok.any() else (0.0, 1.0)
    finger = np.clip((aperture - lo) / max(hi - lo, 1e-9), 0.0, 1.0)
    vz = v_tcp[:, 2]
    rise = np.where(vz > RISE_DEADBAND, 1.0, np.where(vz < -RISE_DEADBAND, -1.0, 0.0))
    if K == 0:  # a hand-only recording: the object features are absent, not zero
        target_id = np.zeros(T, dtype=np.int64)
        of_target = [np.full(T, np.nan)] * 5
    else:
        # Target object: the moving one, else the nearest.
        nearest = np.argmin(np.where(np.isfinite(proximity), proximity, np.inf), axis=1)
        index_of = {int(i): k for k, i in enumerate(object_ids)}
        target_k = np.array(
            [index_of[int(m)] if m else int(n) for m, n in zip(moving, nearest, strict=True)]
        )
        rows = np.arange(T)
        target_id = object_ids[target_k].astype(np.int64)
        of_target = [
            obj_speed[rows, target_k],
            moving.astype(np.float64),
            proximity[rows, target_k],
            np.linalg.norm(tcp_in_obj[rows, target_k, :2], axis=-1),
            obj_height[rows, target_k],
        ]
    speed_o, moving_o, proximity_o, in_object_o, height_o = of_target
    values = np.stack(
        [hand_speed, speed_o, moving_o, finger, proximity_o, rise, in_object_o, height_o], axis=1
    )
    return Features(
        values=values,
        target_object=target_id,
        obj_speed=obj_speed,
        proximity=proximity,
        tcp_in_obj=tcp_in_obj,
        obj_height=obj_height,
    )
