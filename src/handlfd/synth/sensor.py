"""The camera: true poses -> noisy, gappy camera-frame observations.

Everything here is vectorised over samples; every random draw comes from the
``rng`` passed in, so a seed reproduces a recording exactly.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from handlfd.geometry import apply_transform, quat_from_matrix, rotation_from_zy, transform_from_Rp
from handlfd.synth.noise import NoiseModel

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def camera_pose(
    rng: np.random.Generator,
    look_at: FloatArray,
    distance_m: float | None = None,
    elevation_deg: float | None = None,
) -> FloatArray:
    """A random camera pose ``T_ref_cam`` (OpenCV optical axes) looking at the table.

    Distance 0.55-0.95 m from ``look_at``, elevation 35-70 degrees, any
    azimuth, a little roll (thesis 3.3 levelled the camera with a spirit level).
    ``distance_m``, ``elevation_deg``: fixed instead of drawn (the draws are made anyway, so
    every other draw of a seed stays the same).
    """
    dist = rng.uniform(0.55, 0.95)
    elev = np.deg2rad(rng.uniform(35, 70))
    if distance_m is not None:
        dist = float(distance_m)
    if elevation_deg is not None:
        elev = np.deg2rad(float(elevation_deg))
    az = rng.uniform(-np.pi, np.pi)
    offset = dist * np.array([np.cos(elev) * np.cos(az), np.cos(elev) * np.sin(az), np.sin(elev)])
    position = np.asarray(look_at) + offset
    z_cam = -offset / dist
    # Image "down" (y) is the world's down projected on the image plane.
    R = rotation_from_zy(z_cam, np.array([0.0, 0.0, -1.0]))
    roll = np.deg2rad(rng.normal(0, 2.0))
    R = R @ Rotation.from_rotvec([0, 0, roll]).as_matrix()
    return transform_from_Rp(R, position)


def sample_times(
    rng: np.random.Generator,
    rate_hz: float,
    t_start: float,
    t_end: float,
    jitter_s: float,
    skip_prob: float,
) -> FloatArray:
    """Sorted stamps at ``rate_hz`` with jitter and skipped samples, inside [t_start, t_end]."""
    n = int(np.floor((t_end - t_start) * rate_hz)) + 1
    t = t_start + np.arange(n) / rate_hz
    if jitter_s > 0:
        t = t + rng.normal(0.0, jitter_s, n)
    if skip_prob > 0:
        keep = rng.random(n) >= skip_prob
        keep[0] = keep[-1] = True
        t = t[keep]
    t = np.sort(t)
    return t[(t >= t_start) & (t <= t_end)]


def _ray_noise(
    rng: np.random.Generator, p_cam: FloatArray, sigma_lat: float, sigma_depth: float
) -> FloatArray:
    """Noise (..., 3) across (sigma_lat) and along (sigma_depth) the viewing rays of ``p_cam``."""
    ray = p_cam / np.linalg.norm(p_cam, axis=-1, keepdims=True)
    n = rng.normal(0.0, 1.0, p_cam.shape)
    lateral = n - np.sum(n * ray, axis=-1, keepdims=True) * ray
    depth = rng.normal(0.0, 1.0, p_cam.shape[:-1])[..., None] * ray
    return sigma_lat * lateral + sigma_depth * depth


def observe_hand(
    rng: np.random.Generator,
    noise: NoiseModel,
    t: FloatArray,
    kp_cam: FloatArray,
) -> FloatArray:
    """Noisy keypoints (n, 21, 3) in the camera frame, NaN where not estimated."""
    n = kp_cam.shape[0]
    out = kp_cam.copy()
    if noise.keypoint_noise:
        out += _ray_noise(rng, kp_cam, noise.keypoint_sigma_m, noise.keypoint_depth_sigma_m)
        centre = kp_cam.mean(axis=1, keepdims=True)
        out += _ray_noise(
            rng,
            np.broadcast_to(centre, (n, 1, 3)).copy(),
            noise.hand_offset_sigma_m,
            2 * noise.hand_offset_sigma_m,
        )
    if noise.deformation and n:
        duration = t[-1] - t[0]
        for _ in range(rng.poisson(noise.deformation_rate_hz * duration)):
            t0 = rng.uniform(t[0], t[-1])
            t1 = t0 + rng.uniform(*noise.deformation_duration_s)
            rows = np.flatnonzero((t >= t0) & (t <= t1))
            if rows.size == 0:  # at low rates a short burst still hits one sample
                rows = np.array([int(np.argmin(np.abs(t - t0)))])
            k = rng.integers(noise.deformation_keypoints[0], noise.deformation_keypoints[1] + 1)
            which = rng.choice(np.arange(1, 21), size=k, replace=False)
            direction = rng.normal(0, 1, (k, 3))
            direction /= np.linalg.norm(direction, axis=1, keepdims=True)
            jump = direction * rng.uniform(*noise.deformation_jump_m, (k, 1))
            out[np.ix_(rows, which)] += jump[None]
    if noise.keypoint_nans and n:
        partial = np.flatnonzero(rng.random(n) < noise.keypoint_nan_prob)
        for r in partial:
            which = rng.choice(21, size=rng.integers(1, 6), replace=False)
            out[r, which] = np.nan
        whole = rng.random(n) < noise.hand_nan_prob
        out[whole] = np.nan
    if noise.sparse_markers and n:
        untracked = [k for k in range(21) if k not in noise.tracked_keypoints]
        out[:, untracked] = np.nan
        for k in noise.tracked_keypoints:
            lost = _dropout_mask(
                rng,
                t,
                np.full(n, noise.keypoint_gap_rate_hz),
                noise.keypoint_gap_mean_s,
                noise.keypoint_gap_max_s,
            )
            out[lost, k] = np.nan
    return out


def _dropout_mask(
    rng: np.random.Generator,
    t: FloatArray,
    rate_hz: FloatArray,
    mean_s: float,
    max_s: float,
) -> BoolArray:
    """True where a marker is lost: drop-out events start with ``rate_hz`` (per sample)."""
    lost = np.zeros(t.shape, dtype=bool)
    if t.size < 2:
        return lost
    dt = np.diff(t, append=t[-1] + np.median(np.diff(t)))
    starts = np.flatnonzero(rng.random(t.size) < rate_hz * dt)
    for i in starts:
        dur = min(rng.exponential(mean_s), max_s)
        lost[(t >= t[i]) & (t <= t[i] + dur)] = True
    return lost


def observe_marker(
    rng: np.random.Generator,
    noise: NoiseModel,
    t: FloatArray,
    T_cam_marker: FloatArray,
    near_hand: BoolArray,
    *,
    is_reference: bool,
) -> tuple[FloatArray, FloatArray, BoolArray]:
    """Noisy position (n, 3), quaternion (n, 4, x y z w) and visibility (n,) of one marker."""
    p = T_cam_marker[:, :3, 3].copy()
    R = T_cam_marker[:, :3, :3].copy()
    n = t.size
    if noise.marker_noise:
        p += _ray_noise(
            rng, T_cam_marker[:, :3, 3], noise.marker_sigma_m, noise.marker_depth_sigma_m
        )
        rv = rng.normal(0.0, np.deg2rad(noise.marker_rot_sigma_deg), (n, 3))
        R = R @ Rotation.from_rotvec(rv).as_matrix()
    if noise.marker_oscillation:
        ray = p / np.linalg.norm(p, axis=-1, keepdims=True)
        amp = rng.uniform(*noise.oscillation_amplitude_m)
        f = rng.uniform(*noise.oscillation_frequency_hz)
        phase = rng.uniform(0, 2 * np.pi)
        p += (amp * np.sin(2 * np.pi * f * t + phase))[:, None] * ray
    if noise.orientation_outliers:
        bad = np.flatnonzero(rng.random(n) < noise.orientation_outlier_prob)
        if bad.size:
            # The planar-marker ambiguity: a tilt about an axis in the marker plane.
            phi = rng.uniform(0, 2 * np.pi, bad.size)
            axis = np.stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)], axis=1)
            ang = np.deg2rad(rng.uniform(*noise.orientation_outlier_deg, bad.size))
            R[bad] = R[bad] @ Rotation.from_rotvec(axis * ang[:, None]).as_matrix()
        jump = np.flatnonzero(rng.random(n) < noise.position_outlier_prob)
        if jump.size:
            d = rng.normal(0, 1, (jump.size, 3))
            d /= np.linalg.norm(d, axis=1, keepdims=True)
            p[jump] += d * rng.uniform(*noise.position_outlier_m, (jump.size, 1))
    visible = np.ones(n, dtype=bool)
    if is_reference:
        if noise.reference_dropouts:
            rate = np.full(n, noise.reference_dropout_rate_hz)
            visible &= ~_dropout_mask(rng, t, rate, noise.reference_dropout_mean_s, 1.0)
    elif noise.marker_dropouts:
        visible &= rng.random(n) >= noise.marker_miss_prob
        rate = noise.dropout_rate_hz + noise.dropout_rate_near_hand_hz * near_hand
        visible &= ~_dropout_mask(rng, t, rate, noise.dropout_mean_s, noise.dropout_max_s)
    return p, quat_from_matrix(R), visible


def near_hand_mask(p_ref_tcp: FloatArray, p_ref_marker: FloatArray, held: BoolArray) -> BoolArray:
    """Where the hand shades or covers a marker: held, or the TCP above and near it."""
    horizontal = np.linalg.norm(p_ref_tcp[:, :2] - p_ref_marker[:, :2], axis=1)
    above = p_ref_tcp[:, 2] > p_ref_marker[:, 2] - 0.03
    return held | ((horizontal < 0.08) & above)


def to_camera(T_cam_ref: FloatArray, p_ref: FloatArray) -> FloatArray:
    """Points (..., 3) from the reference to the camera frame."""
    return apply_transform(T_cam_ref, p_ref)
