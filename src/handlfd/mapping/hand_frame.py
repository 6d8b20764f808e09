"""The hand frame of thesis 3.4.2: the gripper pose a hand demonstrates.

From three keypoints: B, the index MCP ("index finger ankle"), I, the index
tip, and T, the thumb tip:

- the TCP is the midpoint of I and T;
- z points from B to the TCP (the approach axis);
- y is the thumb-to-index direction made orthogonal to z (the direction in
  which a parallel gripper's fingers open), x = y x z: right-handed.

The aperture is |I - T|.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from handlfd.processing.running import median
from handlfd.recording.format import (
    INDEX_MCP,
    INDEX_TIP,
    MIDDLE_MCP,
    PINKY_MCP,
    RING_MCP,
    THUMB_TIP,
)

FloatArray = NDArray[np.float64]


def tcp_frame_from_keypoints(
    B: FloatArray, I: FloatArray, T: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """TCP position, orientation and aperture from index MCP, index tip and thumb tip.

    Parameters
    ----------
    B, I, T : ndarray, shape (..., 3)
        Index MCP, index tip, thumb tip [m], any common frame.

    Returns
    -------
    p_tcp : ndarray, shape (..., 3)
        TCP [m], midpoint of I and T.
    R_tcp : ndarray, shape (..., 3, 3)
        Columns x, y, z of the hand frame in the same frame. NaN where the
        points are degenerate (I = T, or I - T parallel to z).
    aperture : ndarray, shape (...)
        |I - T| [m].
    """
    B = np.asarray(B, dtype=np.float64)
    I = np.asarray(I, dtype=np.float64)
    T = np.asarray(T, dtype=np.float64)
    p = 0.5 * (I + T)
    opening = I - T
    with np.errstate(invalid="ignore", divide="ignore"):
        z = p - B
        z = z / np.linalg.norm(z, axis=-1, keepdims=True)
        x = np.cross(opening, z)
        x = x / np.linalg.norm(x, axis=-1, keepdims=True)
        y = np.cross(z, x)
    R = np.stack([x, y, z], axis=-1)
    return p, R, np.linalg.norm(opening, axis=-1)


def palm_frame_from_keypoints(keypoints: FloatArray) -> FloatArray:
    """The plain palm-based hand frame: a yardstick for the continuity of the TCP frame.

    z from the index MCP (B) to the TCP, as in :func:`tcp_frame_from_keypoints`; y
    the index MCP -> middle MCP direction made orthogonal to z (defined whatever the
    fingertips do, but blind to how the fingers open); x = y x z.

    Parameters
    ----------
    keypoints : ndarray, shape (..., 21, 3)
        Hand keypoints [m] (recording-format order), any frame.

    Returns
    -------
    R : ndarray, shape (..., 3, 3)
        Columns x, y, z; NaN where a keypoint is missing or degenerate.
    """
    kp = np.asarray(keypoints, dtype=np.float64)
    B, I, T, M = (kp[..., k, :] for k in (INDEX_MCP, INDEX_TIP, THUMB_TIP, MIDDLE_MCP))
    with np.errstate(invalid="ignore", divide="ignore"):
        z = 0.5 * (I + T) - B
        z = z / np.linalg.norm(z, axis=-1, keepdims=True)
        y = M - B
        y = y - np.sum(y * z, axis=-1, keepdims=True) * z
        y = y / np.linalg.norm(y, axis=-1, keepdims=True)
        x = np.cross(y, z)
    return np.stack([x, y, z], axis=-1)


def angular_speed(t: FloatArray, R: FloatArray) -> FloatArray:
    """Angular speed [rad/s] between consecutive orientations: shape (N - 1,), NaN where
    either is missing.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Times [s].
    R : ndarray, shape (N, 3, 3)
        Rotation matrices.
    """
    R = np.asarray(R, dtype=np.float64)
    rel = np.einsum("nji,njk->nik", R[:-1], R[1:])  # R_n^T R_{n+1}
    cos = np.clip((np.trace(rel, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    return np.arccos(cos) / np.diff(np.asarray(t, dtype=np.float64))


#: The thumb-index opening is trusted fully above this width across the approach axis [m] ...
OPENING_TRUSTED_M = 0.035
#: ... and not at all below this one (fingers closed, or the opening along the axis).
OPENING_UNDEFINED_M = 0.015


def _unit(v: FloatArray) -> FloatArray:
    with np.errstate(invalid="ignore", divide="ignore"):
        return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _across(v: FloatArray, z: FloatArray) -> FloatArray:
    """``v`` made orthogonal to the unit vectors ``z``."""
    return v - np.sum(v * z, axis=-1, keepdims=True) * z


def _palm_lateral(kp: FloatArray) -> FloatArray:
    """From the little-finger side of the palm to the index side: (N, 3), NaN if unknown.

    The index and middle MCPs against the ring and little ones; with some of them
    missing, index - little, then index - middle.
    """
    B, M, R, P = (kp[:, k] for k in (INDEX_MCP, MIDDLE_MCP, RING_MCP, PINKY_MCP))
    out = 0.5 * (B + M) - 0.5 * (R + P)
    for fallback in (B - P, B - M):
        missing = ~np.all(np.isfinite(out), axis=1)
        out[missing] = fallback[missing]
    return out


def _smoothstep(x: FloatArray) -> FloatArray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def tcp_frame_from_hand(keypoints: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """TCP pose and aperture from a whole hand: the thesis frame, kept defined by the palm.

    As :func:`tcp_frame_from_keypoints` (TCP the midpoint of I and T, z from B to
    it, y the thumb-index opening across z) wherever the fingers are open. Where
    the opening is ill-defined (a small aperture, thumb and index in line with the
    approach axis, or pointing against the palm's sense), y comes from the palm
    instead: the direction across the MCPs, turned about z by the angle this
    recording's opening keeps from it where it is well defined (their circular
    median). The two blend smoothly by how well the opening is defined, so the
    frame neither spins when the fingers close nor jumps when they open; the
    palm also fixes y's sign (the thumb and index tips crossing do not flip it).

    Parameters
    ----------
    keypoints : ndarray, shape (N, 21, 3)
        Hand keypoints [m] (recording-format order), any frame; NaN = missing.

    Returns
    -------
    p_tcp : ndarray, shape (N, 3)
    R_tcp : ndarray, shape (N, 3, 3)
        NaN where B, I or T is missing (or both y directions are undefined).
    aperture : ndarray, shape (N,)
    """
    kp = np.asarray(keypoints, dtype=np.float64)
    B, I, T = kp[:, INDEX_MCP], kp[:, INDEX_TIP], kp[:, THUMB_TIP]
    p = 0.5 * (I + T)
    z = _unit(p - B)
    opening = _across(I - T, z)
    width = np.linalg.norm(opening, axis=1)
    y_open = _unit(opening)
    lateral = _unit(_across(_palm_lateral(kp), z))
    trust = _smoothstep((width - OPENING_UNDEFINED_M) / (OPENING_TRUSTED_M - OPENING_UNDEFINED_M))
    # The angle about z from the palm's lateral direction to the opening, where both are sure.
    side = np.cross(z, lateral)
    angle = np.arctan2(np.sum(y_open * side, axis=1), np.sum(y_open * lateral, axis=1))
    sure = (trust > 0.999) & np.isfinite(angle)
    offset = 0.0
    if sure.sum() >= 5:
        mean = np.arctan2(np.mean(np.sin(angle[sure])), np.mean(np.cos(angle[sure])))
        offset = float(mean + median(np.angle(np.exp(1j * (angle[sure] - mean)))))
    y_palm = np.cos(offset) * lateral + np.sin(offset) * side
    palm_ok = np.all(np.isfinite(y_palm), axis=1)
    agree = np.clip(np.sum(y_open * y_palm, axis=1) / 0.5, 0.0, 1.0)
    w = np.nan_to_num(trust * agree)[:, None]  # 0 where the opening is unknown
    blended = _unit(w * np.nan_to_num(y_open) + (1.0 - w) * y_palm)
    y = np.where(palm_ok[:, None], blended, y_open)  # without a palm: the thesis frame
    x = np.cross(y, z)
    return p, np.stack([x, y, z], axis=-1), np.linalg.norm(I - T, axis=1)
