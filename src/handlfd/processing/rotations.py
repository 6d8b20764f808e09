"""Orientations on the rotation group: sign continuity, averaging, smoothing, Euler output.

The thesis's shaking gripper (fig. 3.6) came from Euler angles that jump
between +pi and -pi. Here orientations stay quaternions (x, y, z, w) until
output: signs are made continuous (q and -q are one rotation), smoothing
works on the continuous quaternions, and Euler angles (R = Rx Ry Rz, thesis
eq. 3.12) are derived at the end and unwrapped.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from handlfd.geometry import euler_xyz_from_matrix
from handlfd.processing.running import median

FloatArray = NDArray[np.float64]


def quat_continuity(q: FloatArray) -> FloatArray:
    """Flip signs so that consecutive valid quaternions (n, 4) are in the same hemisphere.

    Rows with NaN are skipped (they neither flip nor break the chain).
    """
    q = np.array(q, dtype=np.float64)
    valid = np.flatnonzero(np.all(np.isfinite(q), axis=1))
    if valid.size < 2:
        return q
    qv = q[valid]
    dots = np.sum(qv[1:] * qv[:-1], axis=1)
    flips = np.concatenate([[1.0], np.cumprod(np.where(dots < 0, -1.0, 1.0))])
    q[valid] = qv * flips[:, None]
    return q


def average_quat(q: FloatArray, weights: FloatArray | None = None) -> FloatArray:
    """Chordal L2 mean of rotations (Markley et al. 2007), sign-invariant; (n, 4) -> (4,)."""
    q = np.asarray(q, dtype=np.float64)
    w = np.ones(q.shape[0]) if weights is None else np.asarray(weights, dtype=np.float64)
    M = np.einsum("n,ni,nj->ij", w, q, q)
    vals, vecs = np.linalg.eigh(M)
    mean = vecs[:, np.argmax(vals)]
    return mean if mean[3] >= 0 else -mean


def quat_angle(qa: FloatArray, qb: FloatArray) -> FloatArray:
    """Rotation angle [rad] between quaternions (..., 4), sign-invariant."""
    d = np.abs(np.sum(np.asarray(qa) * np.asarray(qb), axis=-1))
    return 2.0 * np.arccos(np.clip(d, 0.0, 1.0))


def robust_average_quat(
    q: FloatArray, *, min_threshold_deg: float = 5.0, iterations: int = 5
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Rotation average with outliers rejected; returns (mean (4,), inlier mask (n,)).

    Outliers are further than ``max(min_threshold_deg, 3 * 1.4826 * MAD)`` of
    the angles from the current mean.
    """
    q = np.asarray(q, dtype=np.float64)
    inlier = np.ones(q.shape[0], dtype=bool)
    mean = average_quat(q)
    for _ in range(iterations):
        ang = np.degrees(quat_angle(q, mean[None]))
        mad = float(median(np.abs(ang[inlier] - median(ang[inlier]))))
        thr = max(min_threshold_deg, float(median(ang[inlier])) + 3 * 1.4826 * mad)
        new = ang <= thr
        if new.sum() == 0:
            break
        mean = average_quat(q[new])
        if np.array_equal(new, inlier):
            break
        inlier = new
    return mean, inlier


def euler_xyz_continuous(R: FloatArray) -> FloatArray:
    """Euler angles (a, b, c) of R = Rx(a) Ry(b) Rz(c), (T, 3, 3) -> (T, 3), unwrapped in time.

    NaN rotations give NaN angles and do not break the unwrapping.
    """
    R = np.asarray(R, dtype=np.float64)
    out = np.full((R.shape[0], 3), np.nan)
    ok = np.all(np.isfinite(R.reshape(R.shape[0], -1)), axis=1)
    if np.any(ok):
        e = euler_xyz_from_matrix(R[ok])
        out[ok] = np.unwrap(e, axis=0)
    return out


def smooth_orientation(t: FloatArray, q: FloatArray, cutoff_hz: float) -> FloatArray:
    """Smooth sign-continuous quaternions (T, 4) on a uniform time base, renormalised.

    For the small angular spread of a smoothing window this is the smoothing
    on the rotation group to first order; NaN rows stay NaN.
    """
    from handlfd.processing.smoothing import whittaker

    q = quat_continuity(q)
    ok = np.all(np.isfinite(q), axis=1)
    if ok.sum() < 3:
        return q
    fit = whittaker(t[ok], q[ok], t, cutoff_hz, robust=False, order=3)
    out = fit.z / np.linalg.norm(fit.z, axis=1, keepdims=True)
    out[~ok] = np.nan
    return out
