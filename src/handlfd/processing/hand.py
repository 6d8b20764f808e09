"""The hand stream: deformation bursts removed, keypoints smoothed onto the output time base.

A hand's bones keep their length. When the estimator "deforms" the hand
(thesis 3.4.3), a few keypoints jump and the bones at them stretch or
shrink: a keypoint all of whose bones are off is removed (a fingertip, with
one bone, when its parent is not itself off). What the bone test misses,
the robust smoother's bisquare weights reject.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from handlfd.geometry import apply_transform
from handlfd.processing.align import gap_lengths
from handlfd.processing.config import ProcessingConfig
from handlfd.processing.hand_shape import smooth_palm_and_shape
from handlfd.processing.running import median, running_max, running_mean
from handlfd.processing.smoothing import butter_lowpass, whittaker
from handlfd.recording.format import (
    HAND_BONES,
    INDEX_TIP,
    N_KEYPOINTS,
    TCP_KEYPOINTS,
    THUMB_TIP,
)
from handlfd.recording.recording import nanmedian_rows

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: The hand smoother's cut-off stays below this fraction of the hand stream's rate.
MAX_CUTOFF_FRACTION_OF_RATE = 0.3
#: :attr:`HandTrack.fast` keeps the hand's motion below this frequency [Hz] (a shaken hand,
#: 2-4 times a second), and below :data:`FAST_FRACTION_OF_RATE` of the hand stream's rate.
FAST_CUTOFF_HZ = 5.0
FAST_FRACTION_OF_RATE = 0.45
#: Below this cut-off [Hz] (a hand stream slower than about 5.5 Hz) :attr:`HandTrack.fast`
#: is unknown (NaN): such a stream cannot show a hand shaken 2.5 times a second.
FAST_MIN_CUTOFF_HZ = 2.5
#: The fewest keypoints a hand sample needs to count in :attr:`HandTrack.fast`.
FAST_MIN_KEYPOINTS = 5

_PARENT = {child: parent for parent, child in HAND_BONES if child != 17}
_PARENT[17] = 13


def reject_deformations(
    keypoints: FloatArray, tolerance_m: float = 0.015
) -> tuple[FloatArray, BoolArray]:
    """Remove keypoints whose bones have the wrong length.

    Parameters
    ----------
    keypoints : ndarray, shape (N, 21, 3)
        Keypoints [m], any frame; NaN = missing.
    tolerance_m : float
        Minimum deviation [m] from a bone's median length that counts as wrong;
        the threshold is ``max(tolerance_m, 4 * robust std)`` per bone.

    Returns
    -------
    cleaned : ndarray, shape (N, 21, 3)
        Keypoints with the suspect ones set to NaN.
    removed : ndarray, shape (N, 21)
        True where a keypoint was removed.
    """
    n = keypoints.shape[0]
    bad_bone = np.zeros((n, len(HAND_BONES)), dtype=bool)
    known = np.zeros((n, len(HAND_BONES)), dtype=bool)
    for b, (i, j) in enumerate(HAND_BONES):
        length = np.linalg.norm(keypoints[:, i] - keypoints[:, j], axis=1)
        ok = np.isfinite(length)
        known[:, b] = ok
        if ok.sum() < 5:
            continue
        med = median(length[ok])
        dev = np.abs(length - med)
        sigma = 1.4826 * median(dev[ok])
        bad_bone[:, b] = ok & (dev > max(tolerance_m, 4.0 * sigma))
    incident: list[list[int]] = [[] for _ in range(N_KEYPOINTS)]
    for b, (i, j) in enumerate(HAND_BONES):
        incident[i].append(b)
        incident[j].append(b)
    all_bad = np.zeros((n, N_KEYPOINTS), dtype=bool)
    for k in range(N_KEYPOINTS):
        bones = incident[k]
        measurable = known[:, bones]
        all_bad[:, k] = np.all(bad_bone[:, bones] | ~measurable, axis=1) & np.any(
            bad_bone[:, bones], axis=1
        )
    removed = all_bad.copy()
    for k in range(N_KEYPOINTS):
        if len(incident[k]) == 1:  # a fingertip: blame it unless its parent is off itself
            parent = _PARENT[k]
            removed[:, k] &= ~all_bad[:, parent] | (len(incident[parent]) == 1)
    cleaned = keypoints.copy()
    cleaned[removed] = np.nan
    return cleaned, removed


def _adaptive_weights(
    t: FloatArray, kp_ref: FloatArray, grid: FloatArray, cutoff: float, config: ProcessingConfig
) -> FloatArray | None:
    """Penalty multipliers (v0 / v)^2 from the TCP speed of a first, plain fit.

    Demonstrations are mostly slow (approach, grasp, release) with short fast
    transports: smoothing more where the hand is slow and less where it is fast
    lowers both the noise and the lag. The speed is the local maximum over
    0.5 s, so that a motion's start and end count as fast.
    """
    if config.adaptive_range <= 1.0 or config.smoother_order < 3:
        return None
    tcp = 0.5 * (kp_ref[:, INDEX_TIP] + kp_ref[:, THUMB_TIP])
    if np.all(np.isfinite(tcp), axis=1).sum() < 3:
        return None
    z = whittaker(t, tcp, grid, cutoff, robust=False, order=config.smoother_order).z
    dt = float(grid[1] - grid[0])
    speed = np.linalg.norm(np.gradient(z, dt, axis=0), axis=1)
    window = max(1, int(round(0.5 / dt)))
    speed = running_mean(running_max(speed, window), window)
    g = config.adaptive_range
    return np.clip((config.adaptive_speed_m_s / np.maximum(speed, 1e-4)) ** 2, 1.0 / g, g)


@dataclass(frozen=True)
class HandTrack:
    """The smoothed hand on the output time base.

    Attributes
    ----------
    keypoints : ndarray, shape (T, 21, 3)
        Keypoints [m] in the reference frame; NaN inside gaps longer than the limit.
    valid : ndarray, shape (T,)
        True where B, I and T are all known.
    removed_deformations : int
        Keypoint observations removed by the bone test.
    removed_outliers : int
        Keypoint observations rejected by the robust smoother.
    missing : int
        Keypoint observations that were not estimated (NaN) in the recording.
    longest_gap_s : float
        Longest stretch without B, I and T all observed.
    unfilled_s : float
        Time [s] of the output left missing because a gap was too long.
    fast : ndarray, shape (T, 3)
        The hand's motion faster than the smoothing keeps [m] (:func:`fast_motion`): what a
        shaken hand does, and the noise; NaN where not known (a sparse hand stream).
    """

    keypoints: FloatArray
    valid: BoolArray
    removed_deformations: int
    removed_outliers: int
    missing: int
    longest_gap_s: float
    unfilled_s: float
    fast: FloatArray


def fast_motion(
    t: FloatArray, kp_ref: FloatArray, smoothed: FloatArray, grid: FloatArray
) -> FloatArray:
    """The whole hand's motion that the smoothing took out, on ``grid`` (T, 3) [m].

    At each hand sample the cleaned keypoints ``kp_ref`` (N, 21, 3) minus the smoothed ones
    (``smoothed`` (T, 21, 3) on ``grid``) at its time; the median over the keypoints (the
    hand moves as a whole, one keypoint's noise or a finger's own motion does not), smoothed
    onto the grid at :data:`FAST_CUTOFF_HZ` (the Whittaker smoother of the keypoints). What
    is left is a hand shaken faster than the smoothing follows, and the estimate's noise.
    NaN where a hand sample had fewer than :data:`FAST_MIN_KEYPOINTS` keypoints, and
    everywhere when the stream is too sparse to show a shake (:data:`FAST_MIN_CUTOFF_HZ`)."""
    out = np.full((grid.size, 3), np.nan)
    if t.size < 8 or grid.size < 16:
        return out
    rate = 1.0 / float(median(np.diff(t)))
    grid_rate = (grid.size - 1) / float(grid[-1] - grid[0])
    cutoff = min(FAST_CUTOFF_HZ, FAST_FRACTION_OF_RATE * rate, FAST_FRACTION_OF_RATE * grid_rate)
    if cutoff < FAST_MIN_CUTOFF_HZ:
        return out
    at = np.empty((t.size, N_KEYPOINTS, 3))
    flat = smoothed.reshape(grid.size, -1)
    for c in range(flat.shape[1]):
        at.reshape(t.size, -1)[:, c] = np.interp(t, grid, flat[:, c])
    residual = kp_ref - at
    enough = np.isfinite(residual[..., 0]).sum(axis=1) >= FAST_MIN_KEYPOINTS
    if enough.sum() < 8:
        return out
    r = residual[enough]  # (m, 21, 3): the median over the keypoints of each coordinate
    common = nanmedian_rows(r.transpose(0, 2, 1).reshape(-1, r.shape[1])).reshape(-1, 3)
    ts = t[enough]
    ok = np.all(np.isfinite(common), axis=1)
    ts, common = ts[ok], common[ok]
    if ts.size < 8:
        return out
    fast = whittaker(ts, common, grid, cutoff, robust=False).z
    inside = gap_lengths(grid, ts) <= max(3.0 / rate, 0.2)
    out[inside] = fast[inside]
    return out


def _smooth_keypoint(
    t: FloatArray,
    y: FloatArray,
    grid: FloatArray,
    k: int,
    rate: float,
    limit: float,
    weights: FloatArray | None,
    config: ProcessingConfig,
) -> tuple[FloatArray, int]:
    """One keypoint (N, 3) smoothed on its own onto ``grid``; and its rejected observations."""
    cutoff = config.tcp_cutoff_hz if k in (INDEX_TIP, THUMB_TIP) else config.hand_cutoff_hz
    cutoff = min(cutoff, limit)
    obs = np.all(np.isfinite(y), axis=1)
    if config.hand_filter == "butterworth":
        # The thesis's filter: gaps filled first (lightly smoothed), then a
        # zero-phase Butterworth low-pass at the cut-off.
        fit = whittaker(
            t,
            y,
            grid,
            0.45 * rate,
            robust=config.hand_robust,
            robust_scale_floor=0.008,
            order=config.smoother_order,
        )
        z = butter_lowpass(fit.z, cutoff, config.rate_hz)
    else:
        fit = whittaker(
            t,
            y,
            grid,
            cutoff,
            robust=config.hand_robust,
            robust_scale_floor=0.008,
            order=config.smoother_order,
            penalty_weights=weights,
        )
        z = fit.z.copy()
    return z, int(np.count_nonzero(obs & (fit.weights == 0)))


def smooth_hand(
    t: FloatArray,
    keypoints_cam: FloatArray,
    T_ref_cam: FloatArray,
    grid: FloatArray,
    config: ProcessingConfig,
) -> HandTrack:
    """Clean, transform to the reference frame and smooth every keypoint onto ``grid``."""
    cleaned, removed = reject_deformations(keypoints_cam, config.bone_tolerance_m)
    kp_ref = apply_transform(T_ref_cam, cleaned)
    out = np.full((grid.size, N_KEYPOINTS, 3), np.nan)
    outliers = 0
    # A stream sampled at r Hz resolves nothing above r/2: keep the cut-off well
    # below that (a sparse stream smoothed at a high cut-off rings between samples).
    rate = 1.0 / float(median(np.diff(t))) if t.size > 1 else config.rate_hz
    limit = MAX_CUTOFF_FRACTION_OF_RATE * rate
    weights = _adaptive_weights(t, kp_ref, grid, min(config.tcp_cutoff_hz, limit), config)
    modelled = None
    if config.hand_model == "palm" and config.hand_filter == "adaptive":
        modelled = smooth_palm_and_shape(
            t,
            kp_ref,
            grid,
            cutoff_hz=min(config.tcp_cutoff_hz, limit),
            rotation_cutoff_hz=min(config.orientation_cutoff_hz, limit),
            shape_cutoff_hz=config.shape_cutoff_hz,
            max_cutoff_hz=limit,
            outlier_floor_m=config.hand_outlier_m,
            penalty_weights=weights,
            R_ref_cam=T_ref_cam[:3, :3],
            order=config.smoother_order,
        )
    if modelled is not None:
        out, temporal, outliers = modelled
        removed |= temporal
        kp_ref = np.where(temporal[..., None], np.nan, kp_ref)
    for k in range(N_KEYPOINTS):
        obs = np.all(np.isfinite(kp_ref[:, k]), axis=1)
        if obs.sum() < 3:
            out[:, k] = np.nan
            continue
        if modelled is None:
            out[:, k], rejected = _smooth_keypoint(
                t, kp_ref[:, k], grid, k, rate, limit, weights, config
            )
            outliers += rejected
        out[gap_lengths(grid, t[obs]) > config.max_gap_s, k] = np.nan
    bit = np.all(np.isfinite(keypoints_cam[:, TCP_KEYPOINTS]), axis=(1, 2))
    bit_t = t[bit]
    gaps = (
        np.diff(np.concatenate([[t[0]], bit_t, [t[-1]]]))
        if bit_t.size
        else np.array([t[-1] - t[0]])
    )
    valid = np.all(np.isfinite(out[:, TCP_KEYPOINTS]), axis=(1, 2))
    dt = (grid[-1] - grid[0]) / max(grid.size - 1, 1)
    fast = fast_motion(t, kp_ref, out, grid)
    return HandTrack(
        keypoints=out,
        valid=valid,
        removed_deformations=int(removed.sum()),
        removed_outliers=outliers,
        missing=int((~np.all(np.isfinite(keypoints_cam), axis=2)).sum()),
        longest_gap_s=float(gaps.max()),
        unfilled_s=float((~valid).sum() * dt),
        fast=fast,
    )
