"""Rigid transforms and rotations, the one convention of handlfd.

Notation
--------
- ``T_a_b`` is a homogeneous 4x4 transform that maps points from frame *b*
  to frame *a*: ``p_a = T_a_b @ p_b``. Chains cancel subscripts:
  ``T_ref_tcp = T_ref_cam @ T_cam_tcp`` (thesis eqs. 3.2-3.8).
- Quaternions are **(x, y, z, w)** everywhere in handlfd, the order of the
  recording CSV files and of :mod:`scipy.spatial.transform`. Conversions to
  other orders happen only at the edges (e.g. ``movement_primitives`` wants
  w, x, y, z) and are named so.
- Euler angles are the simulator convention of thesis eq. 3.12,
  ``R = Rx(a) @ Ry(b) @ Rz(c)`` (intrinsic X-Y-Z), derived only for output.

All functions are vectorised over leading axes: a ``(..., 4, 4)`` stack of
transforms, a ``(..., 4)`` stack of quaternions. scipy's Rotation is imported by the
functions that use it: reading a recording (``handlfd inspect``) needs none of it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: Quaternions with a norm below this are "no rotation at all" (tracker glitch).
QUAT_MIN_NORM = 1e-6


def matrix_from_quat(q: FloatArray) -> FloatArray:
    """Rotation matrices from unit quaternions (x, y, z, w).

    Parameters
    ----------
    q : ndarray, shape (..., 4)
        Quaternions (x, y, z, w); need not be normalised, must be non-zero.

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    q = np.asarray(q, dtype=np.float64)
    lead = q.shape[:-1]
    from scipy.spatial.transform import Rotation

    return Rotation.from_quat(q.reshape(-1, 4)).as_matrix().reshape(*lead, 3, 3)


def quat_from_matrix(R: FloatArray) -> FloatArray:
    """Unit quaternions (x, y, z, w), canonical sign (w >= 0), from rotations ``(..., 3, 3)``."""
    R = np.asarray(R, dtype=np.float64)
    lead = R.shape[:-2]
    from scipy.spatial.transform import Rotation

    q = Rotation.from_matrix(R.reshape(-1, 3, 3)).as_quat().reshape(*lead, 4)
    return canonical_quat(q)


def canonical_quat(q: FloatArray) -> FloatArray:
    """Choose the sign of each quaternion so that w > 0 (q and -q are one rotation).

    When w is zero (a half turn), the first non-zero of x, y, z is made positive,
    so that the choice is unique.
    """
    q = np.asarray(q, dtype=np.float64)
    order = q[..., [3, 0, 1, 2]]
    nonzero = np.abs(order) > 1e-12
    first = np.argmax(nonzero, axis=-1)[..., None]
    lead = np.take_along_axis(order, first, axis=-1)
    return q * np.where(lead < 0.0, -1.0, 1.0)


def normalize_quat(q: FloatArray) -> FloatArray:
    """Scale quaternions ``(..., 4)`` to unit norm."""
    q = np.asarray(q, dtype=np.float64)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def transform_from_pq(p: FloatArray, q: FloatArray) -> FloatArray:
    """Homogeneous transforms from positions ``(..., 3)`` and quaternions (x, y, z, w)."""
    p = np.asarray(p, dtype=np.float64)
    R = matrix_from_quat(q)
    return transform_from_Rp(R, p)


def transform_from_Rp(R: FloatArray, p: FloatArray) -> FloatArray:
    """Homogeneous transforms from rotations ``(..., 3, 3)`` and translations ``(..., 3)``."""
    R = np.asarray(R, dtype=np.float64)
    p = np.asarray(p, dtype=np.float64)
    lead = np.broadcast_shapes(R.shape[:-2], p.shape[:-1])
    T = np.zeros((*lead, 4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = p
    T[..., 3, 3] = 1.0
    return T


def pq_from_transform(T: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Positions ``(..., 3)`` and quaternions ``(..., 4)`` (x, y, z, w, w >= 0) of transforms."""
    T = np.asarray(T, dtype=np.float64)
    return T[..., :3, 3].copy(), quat_from_matrix(T[..., :3, :3])


def invert_transform(T: FloatArray) -> FloatArray:
    """Inverse of rigid transforms (thesis eq. 3.8): ``[R^T, -R^T r; 0, 1]``."""
    T = np.asarray(T, dtype=np.float64)
    R = T[..., :3, :3]
    r = T[..., :3, 3]
    Rt = np.swapaxes(R, -1, -2)
    out = np.zeros_like(T)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, r)
    out[..., 3, 3] = 1.0
    return out


def apply_transform(T: FloatArray, p: FloatArray) -> FloatArray:
    """Apply transforms ``(..., 4, 4)`` to points ``(..., 3)`` (broadcasting leading axes)."""
    T = np.asarray(T, dtype=np.float64)
    p = np.asarray(p, dtype=np.float64)
    return np.einsum("...ij,...j->...i", T[..., :3, :3], p) + T[..., :3, 3]


def euler_xyz_from_matrix(R: FloatArray) -> FloatArray:
    """Euler angles (a, b, c) [rad] with ``R = Rx(a) @ Ry(b) @ Rz(c)`` (thesis eq. 3.12).

    Parameters
    ----------
    R : ndarray, shape (..., 3, 3)

    Returns
    -------
    ndarray, shape (..., 3)
        a, c in (-pi, pi], b in [-pi/2, pi/2].
    """
    R = np.asarray(R, dtype=np.float64)
    lead = R.shape[:-2]
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(R.reshape(-1, 3, 3)).as_euler("XYZ").reshape(*lead, 3)


def matrix_from_euler_xyz(e: FloatArray) -> FloatArray:
    """Rotation matrices ``Rx(a) @ Ry(b) @ Rz(c)`` from Euler angles ``(..., 3)`` [rad]."""
    e = np.asarray(e, dtype=np.float64)
    lead = e.shape[:-1]
    from scipy.spatial.transform import Rotation

    return Rotation.from_euler("XYZ", e.reshape(-1, 3)).as_matrix().reshape(*lead, 3, 3)


def rot_z(angle: FloatArray | float) -> FloatArray:
    """Rotation matrices about z by ``angle`` [rad], shape ``(..., 3, 3)``."""
    a = np.asarray(angle, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    R = np.zeros((*a.shape, 3, 3))
    R[..., 0, 0] = c
    R[..., 0, 1] = -s
    R[..., 1, 0] = s
    R[..., 1, 1] = c
    R[..., 2, 2] = 1.0
    return R


def yaw_from_matrix(R: FloatArray) -> FloatArray:
    """Heading [rad] of the x axis of ``R`` projected on the x-y plane."""
    R = np.asarray(R, dtype=np.float64)
    return np.arctan2(R[..., 1, 0], R[..., 0, 0])


def rotation_from_zy(z: FloatArray, y_hint: FloatArray) -> FloatArray:
    """Right-handed rotation whose z axis is ``z`` and whose y axis is ``y_hint`` made orthogonal.

    Parameters
    ----------
    z, y_hint : ndarray, shape (..., 3)
        Need not be unit; ``y_hint`` must not be parallel to ``z``.

    Returns
    -------
    ndarray, shape (..., 3, 3)
        Columns are the x, y, z axes.
    """
    z = np.asarray(z, dtype=np.float64)
    z = z / np.linalg.norm(z, axis=-1, keepdims=True)
    x = np.cross(y_hint, z)
    x = x / np.linalg.norm(x, axis=-1, keepdims=True)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=-1)


def angle_between_rotations(Ra: FloatArray, Rb: FloatArray) -> FloatArray:
    """Geodesic angle [rad] between rotations ``(..., 3, 3)``."""
    Ra = np.asarray(Ra, dtype=np.float64)
    Rb = np.asarray(Rb, dtype=np.float64)
    M = np.einsum("...ji,...jk->...ik", Ra, Rb)
    c = (np.trace(M, axis1=-2, axis2=-1) - 1.0) / 2.0
    return np.arccos(np.clip(c, -1.0, 1.0))


def angle_between_vectors(a: FloatArray, b: FloatArray) -> FloatArray:
    """Angle [rad] between vectors ``(..., 3)``."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    c = np.sum(a * b, axis=-1) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))
    return np.arccos(np.clip(c, -1.0, 1.0))
