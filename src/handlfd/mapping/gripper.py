"""The gripper the hand commands: open/closed state and the hand pose in each object's frame."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from handlfd.geometry import invert_transform, pq_from_transform, transform_from_pq

FloatArray = NDArray[np.float64]


def grip_state(aperture: FloatArray, hysteresis_m: float = 0.005) -> NDArray[np.bool_]:
    """Closed (True) / open state of the fingers with hysteresis around the mean aperture.

    The thesis split the fingertip distance at its mean (3.6.1); a band of
    +/- ``hysteresis_m`` around it keeps noise from chattering the state: it
    closes when the aperture falls below ``mean - h`` and opens above ``mean + h``.

    Parameters
    ----------
    aperture : ndarray, shape (T,)
        |index tip - thumb tip| [m]; NaN samples keep the previous state.
    """
    a = np.asarray(aperture, dtype=np.float64)
    if hysteresis_m < 0:
        raise ValueError(f"the hysteresis must not be negative, got {hysteresis_m}")
    ok = np.isfinite(a)
    if not ok.any():
        return np.zeros(a.shape, dtype=bool)
    mean = float(np.mean(a[ok]))
    lo, hi = mean - hysteresis_m, mean + hysteresis_m
    # The state is the last crossing's: below the band closes, above it opens (the band
    # has no width below zero, so a sample never does both); before any, the first's side.
    i = np.arange(a.size)
    with np.errstate(invalid="ignore"):
        last_close = np.maximum.accumulate(np.where(a < lo, i, -1))
        last_open = np.maximum.accumulate(np.where(a > hi, i, -1))
    first_closed = bool(a[ok][0] < mean)
    return np.where(last_close == last_open, first_closed, last_close > last_open)


def hand_in_object_frames(
    p_ref_tcp: FloatArray, q_ref_tcp: FloatArray, p_ref_obj: FloatArray, q_ref_obj: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """o_T_h (thesis eq. 3.6) for every sample and object.

    Parameters
    ----------
    p_ref_tcp, q_ref_tcp : ndarray, shapes (T, 3), (T, 4)
    p_ref_obj, q_ref_obj : ndarray, shapes (T, K, 3), (T, K, 4)

    Returns
    -------
    p_obj_tcp : ndarray, shape (T, K, 3)
        TCP position [m] in each object's (marker) frame.
    q_obj_tcp : ndarray, shape (T, K, 4)
        TCP orientation (x, y, z, w) in each object's frame.
    """
    T, K = p_ref_obj.shape[:2]
    p_out = np.full((T, K, 3), np.nan)
    q_out = np.full((T, K, 4), np.nan)
    ok_h = np.all(np.isfinite(p_ref_tcp), axis=1) & np.all(np.isfinite(q_ref_tcp), axis=1)
    for k in range(K):
        ok = (
            ok_h
            & np.all(np.isfinite(p_ref_obj[:, k]), axis=1)
            & np.all(np.isfinite(q_ref_obj[:, k]), axis=1)
        )
        if not ok.any():
            continue
        T_ref_obj = transform_from_pq(p_ref_obj[ok, k], q_ref_obj[ok, k])
        T_ref_tcp = transform_from_pq(p_ref_tcp[ok], q_ref_tcp[ok])
        p, q = pq_from_transform(invert_transform(T_ref_obj) @ T_ref_tcp)
        p_out[ok, k], q_out[ok, k] = p, q
    return p_out, q_out
