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
transforms, a ``(..., 4)`` stack of quaternions. The conversions follow the
algorithms of scipy's ``Rotation`` (quaternion normalised before ``as_matrix``; the
largest of four candidates in ``from_matrix``, after an SVD for matrices that are not
orthogonal; Bernardes & Viollet's ``as_euler``) in numpy: importing
``scipy.spatial.transform`` costs about 0.1-0.25 s, a third of ``handlfd process``. The
conversions give ``Rotation``'s very bits; the slerp agrees with scipy's ``Slerp`` to a
few units of the last place (tests/test_geometry.py checks both).
"""

from __future__ import annotations

import math
import warnings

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
    return _matrix_of_unit_quat(_unit_quat(np.asarray(q, dtype=np.float64)))


def quat_from_matrix(R: FloatArray) -> FloatArray:
    """Unit quaternions (x, y, z, w), canonical sign (w >= 0), from rotations ``(..., 3, 3)``."""
    return canonical_quat(_quat_of_matrix(np.asarray(R, dtype=np.float64)))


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
    return _euler_xyz_of_quat(_quat_of_matrix(np.asarray(R, dtype=np.float64)))


def matrix_from_euler_xyz(e: FloatArray) -> FloatArray:
    """Rotation matrices ``Rx(a) @ Ry(b) @ Rz(c)`` from Euler angles ``(..., 3)`` [rad]."""
    e = np.asarray(e, dtype=np.float64)
    q = _axis_quat(0, e[..., 0])
    q = compose_quat(q, _axis_quat(1, e[..., 1]))
    return _matrix_of_unit_quat(compose_quat(q, _axis_quat(2, e[..., 2])))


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


def wrap_quarter_turn(angle: float) -> float:
    """``angle`` [rad] wrapped to [-45, 45) degrees: a cube looks the same every 90 degrees."""
    return float((angle + np.pi / 4) % (np.pi / 2) - np.pi / 4)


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


def compose_quat(p: FloatArray, q: FloatArray) -> FloatArray:
    """Hamilton products ``p * q`` of quaternions (x, y, z, w), ``(..., 4)`` (``q`` acts first)."""
    p = np.asarray(p, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    cross = np.cross(p[..., :3], q[..., :3])
    pw, qw = p[..., 3], q[..., 3]
    xyz = [pw * q[..., i] + qw * p[..., i] + cross[..., i] for i in range(3)]
    w = pw * qw - p[..., 0] * q[..., 0] - p[..., 1] * q[..., 1] - p[..., 2] * q[..., 2]
    return np.stack([*xyz, w], axis=-1)


def slerp_matrices(R0: FloatArray, R1: FloatArray, s: FloatArray) -> FloatArray:
    """Rotations ``(n, 3, 3)`` at fractions ``s`` (n,) of the geodesic from ``R0`` to ``R1``.

    scipy's ``Slerp([0, 1], Rotation.from_matrix([R0, R1]))(s).as_matrix()``.
    """
    q0 = _quat_of_matrix(np.asarray(R0, dtype=np.float64))
    return _slerp(q0, _quat_of_matrix(np.asarray(R1, dtype=np.float64)), s)


def slerp_quat_matrices(q0: FloatArray, q1: FloatArray, s: FloatArray) -> FloatArray:
    """As :func:`slerp_matrices`, the ends given as quaternions (x, y, z, w), any norm."""
    q0 = _unit_quat(np.asarray(q0, dtype=np.float64))
    return _slerp(q0, _unit_quat(np.asarray(q1, dtype=np.float64)), s)


def _slerp(q0: FloatArray, q1: FloatArray, s: FloatArray) -> FloatArray:
    """``q0`` composed with the fraction ``s`` of the rotation vector of ``q0^-1 q1``.

    Each product is normalised, as scipy's ``Rotation.__mul__`` does.
    """
    inv0 = q0 * np.array([-1.0, -1.0, -1.0, 1.0])
    rotvec = _rotvec_of_quat(_unit_quat(compose_quat(inv0, q1)))
    part = _quat_of_rotvec(np.asarray(s, dtype=np.float64)[:, None] * rotvec)
    return _matrix_of_unit_quat(_unit_quat(compose_quat(q0, part)))


def _unit_quat(q: FloatArray) -> FloatArray:
    norm = np.sqrt(np.sum(q * q, axis=-1, keepdims=True))
    if np.any(norm == 0.0):
        raise ValueError("Found zero norm quaternions in `quat`.")
    return q / norm


def _matrix_of_unit_quat(q: FloatArray) -> FloatArray:
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    x2, y2, z2, w2 = x * x, y * y, z * z, w * w
    xy, zw, xz, yw, yz, xw = x * y, z * w, x * z, y * w, y * z, x * w
    rows = [
        x2 - y2 - z2 + w2,
        2 * (xy - zw),
        2 * (xz + yw),
        2 * (xy + zw),
        -x2 + y2 - z2 + w2,
        2 * (yz - xw),
        2 * (xz - yw),
        2 * (yz + xw),
        -x2 - y2 + z2 + w2,
    ]
    return np.stack(rows, axis=-1).reshape(*q.shape[:-1], 3, 3)


def _det3(R: FloatArray) -> FloatArray:
    """Determinants of ``(..., 3, 3)`` matrices by cofactors (a sign test needs no LU)."""
    return (
        R[..., 0, 0] * (R[..., 1, 1] * R[..., 2, 2] - R[..., 1, 2] * R[..., 2, 1])
        - R[..., 0, 1] * (R[..., 1, 0] * R[..., 2, 2] - R[..., 1, 2] * R[..., 2, 0])
        + R[..., 0, 2] * (R[..., 1, 0] * R[..., 2, 1] - R[..., 1, 1] * R[..., 2, 0])
    )


def _quat_of_matrix(R: FloatArray) -> FloatArray:
    """Unit quaternions of rotations ``(..., 3, 3)``: Shepperd's largest-of-four candidates."""
    if np.any(_det3(R) <= 0):
        raise ValueError("Non-positive determinant (left-handed or null coordinate frame).")
    gram = R @ np.swapaxes(R, -1, -2)
    eye = np.eye(3)
    # np.isclose(gram, eye, atol=1e-12) for finite values, without its overhead.
    orthogonal = np.all(np.abs(gram - eye) <= 1e-12 + 1e-5 * eye, axis=(-2, -1))
    if not np.all(orthogonal):
        R = R.copy()
        U, _, Vt = np.linalg.svd(R[~orthogonal], full_matrices=False)
        R[~orthogonal] = U @ Vt
    trace = R[..., 0, 0] + R[..., 1, 1] + R[..., 2, 2]
    choice = np.argmax(np.stack([R[..., 0, 0], R[..., 1, 1], R[..., 2, 2], trace], -1), -1)
    cases = [
        [
            1 - trace + 2 * R[..., 0, 0],
            R[..., 1, 0] + R[..., 0, 1],
            R[..., 2, 0] + R[..., 0, 2],
            R[..., 2, 1] - R[..., 1, 2],
        ],
        [
            R[..., 1, 0] + R[..., 0, 1],
            1 - trace + 2 * R[..., 1, 1],
            R[..., 2, 1] + R[..., 1, 2],
            R[..., 0, 2] - R[..., 2, 0],
        ],
        [
            R[..., 2, 0] + R[..., 0, 2],
            R[..., 2, 1] + R[..., 1, 2],
            1 - trace + 2 * R[..., 2, 2],
            R[..., 1, 0] - R[..., 0, 1],
        ],
        [
            R[..., 2, 1] - R[..., 1, 2],
            R[..., 0, 2] - R[..., 2, 0],
            R[..., 1, 0] - R[..., 0, 1],
            1 + trace,
        ],
    ]
    q = np.empty((*R.shape[:-2], 4))
    for k, case in enumerate(cases):
        q = np.where((choice == k)[..., None], np.stack(case, axis=-1), q)
    return _unit_quat(q)


def _euler_xyz_of_quat(q: FloatArray) -> FloatArray:
    """Intrinsic X-Y-Z angles of unit quaternions (Bernardes & Viollet 2022), as scipy.

    The arc tangents are the C library's (``math.atan2``), as in scipy's compiled
    ``as_euler``, and angles are brought into [-pi, pi] the same way: the same bits.
    """
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    a, b, c, d = w - y, z - x, y + w, -x - z  # the sequence's axes k=x, j=y, i=z, sign -1
    half_sum, half_diff = _atan2(b, a), _atan2(d, c)
    middle = 2 * _atan2(np.hypot(c, d), np.hypot(a, b))
    near_0, near_pi = np.abs(middle) <= 1e-7, np.abs(middle - np.pi) <= 1e-7
    regular = ~(near_0 | near_pi)
    if not np.all(regular):
        warnings.warn(
            "Gimbal lock detected. Setting third angle to zero since it is not possible "
            "to uniquely determine all angles.",
            stacklevel=3,
        )
    first = np.where(near_0, 2 * half_sum, 2 * half_diff)
    third = np.where(regular, half_sum - half_diff, 0.0)
    first = np.where(regular, half_sum + half_diff, first) * -1.0
    angles = np.stack([first, middle - np.pi / 2, third], axis=-1)
    angles = np.where(angles < -np.pi, angles + 2 * np.pi, angles)
    return np.where(angles > np.pi, angles - 2 * np.pi, angles)


def _atan2(y: FloatArray, x: FloatArray) -> FloatArray:
    """The C library's atan2, elementwise (numpy's own may differ in the last bit)."""
    return np.asarray(np.frompyfunc(math.atan2, 2, 1)(y, x), dtype=np.float64)


def _axis_quat(axis: int, angle: FloatArray) -> FloatArray:
    q = np.zeros((*np.shape(angle), 4))
    q[..., 3] = np.cos(angle / 2.0)
    q[..., axis] = np.sin(angle / 2.0)
    return q


def _rotvec_of_quat(q: FloatArray) -> FloatArray:
    q = _canonical_quat_scipy(q)
    angle = 2 * np.arctan2(np.linalg.norm(q[..., :3], axis=-1), q[..., 3])
    small = angle <= 1e-3
    angle2 = angle**2
    with np.errstate(divide="ignore", invalid="ignore"):
        large = angle / np.sin(angle / 2.0)
    scale = np.where(small, 2 + angle2 / 12 + 7 * angle2**2 / 2880, large)
    return scale[..., None] * q[..., :3]


def _quat_of_rotvec(rotvec: FloatArray) -> FloatArray:
    angle = np.linalg.norm(rotvec, axis=-1, keepdims=True)
    small = angle <= 1e-3
    angle2 = angle**2
    with np.errstate(divide="ignore", invalid="ignore"):
        large = np.sin(angle / 2) / angle
    scale = np.where(small, 0.5 - angle2 / 48 + angle2**2 / 3840, large)
    return np.concatenate([rotvec * scale, np.cos(angle / 2)], axis=-1)


def _canonical_quat_scipy(q: FloatArray) -> FloatArray:
    """scipy's canonical sign: w > 0, or the first non-zero of x, y, z positive when w is 0."""
    w0 = q[..., 3] == 0
    flip = (q[..., 3] < 0) | (w0 & (q[..., 0] < 0))
    wx0 = w0 & (q[..., 0] == 0)
    flip |= wx0 & (q[..., 1] < 0)
    flip |= wx0 & (q[..., 1] == 0) & (q[..., 2] < 0)
    return np.where(flip[..., None], -q, q)
