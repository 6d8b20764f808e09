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
