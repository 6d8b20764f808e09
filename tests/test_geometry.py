"""Property tests of the transforms and rotations, and the Euler convention of thesis eq. 3.13."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from handlfd.geometry import (
    apply_transform,
    canonical_quat,
    euler_xyz_from_matrix,
    invert_transform,
    matrix_from_euler_xyz,
    matrix_from_quat,
    pq_from_transform,
    quat_from_matrix,
    slerp_matrices,
    slerp_quat_matrices,
    transform_from_pq,
)

ATOL = 1e-9
finite = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False)
quats = arrays(np.float64, 4, elements=st.floats(-1, 1)).filter(lambda q: np.linalg.norm(q) > 0.1)
vecs = arrays(np.float64, 3, elements=finite)


def _Rx(a):
    return np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])


def _Ry(b):
    return np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])


def _Rz(c):
    return np.array([[np.cos(c), -np.sin(c), 0], [np.sin(c), np.cos(c), 0], [0, 0, 1]])


@given(quats, vecs)
def test_inverse(q, p) -> None:
    T = transform_from_pq(p, q)
    np.testing.assert_allclose(T @ invert_transform(T), np.eye(4), atol=ATOL)
    np.testing.assert_allclose(invert_transform(T) @ T, np.eye(4), atol=ATOL)


@given(quats, vecs, quats, vecs, vecs)
def test_composition_cancels_subscripts(q1, p1, q2, p2, x) -> None:
    T_a_b = transform_from_pq(p1, q1)
    T_b_c = transform_from_pq(p2, q2)
    T_a_c = T_a_b @ T_b_c
    np.testing.assert_allclose(
        apply_transform(T_a_c, x), apply_transform(T_a_b, apply_transform(T_b_c, x)), atol=1e-8
    )


@given(quats, vecs)
def test_pose_round_trip_and_quaternion_sign(q, p) -> None:
    T = transform_from_pq(p, q)
    p2, q2 = pq_from_transform(T)
    np.testing.assert_allclose(p2, p, atol=ATOL)
    qn = q / np.linalg.norm(q)
    # q and -q are the same rotation; the canonical one has w >= 0.
    np.testing.assert_allclose(matrix_from_quat(qn), matrix_from_quat(-qn), atol=ATOL)
    np.testing.assert_allclose(q2, canonical_quat(qn), atol=1e-7)
    assert q2[3] >= -1e-12  # w >= 0; a w within 1e-12 of zero counts as zero


@given(quats)
def test_matrix_quat_round_trip(q) -> None:
    R = matrix_from_quat(q)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=ATOL)
    assert np.linalg.det(R) > 0
    np.testing.assert_allclose(matrix_from_quat(quat_from_matrix(R)), R, atol=ATOL)


@settings(max_examples=200)
@given(
    st.floats(-np.pi, np.pi),
    st.floats(-np.pi / 2 + 1e-3, np.pi / 2 - 1e-3),
    st.floats(-np.pi, np.pi),
)
def test_euler_convention_is_eq_3_13(a, b, c) -> None:
    """R = Rx(a) Ry(b) Rz(c), written out as in thesis eq. 3.13."""
    R = _Rx(a) @ _Ry(b) @ _Rz(c)
    np.testing.assert_allclose(matrix_from_euler_xyz(np.array([a, b, c])), R, atol=ATOL)
    e = euler_xyz_from_matrix(R)
    np.testing.assert_allclose(_Rx(e[0]) @ _Ry(e[1]) @ _Rz(e[2]), R, atol=1e-8)


def test_vectorised_shapes() -> None:
    rng = np.random.default_rng(0)
    q = rng.normal(size=(5, 7, 4))
    p = rng.normal(size=(5, 7, 3))
    T = transform_from_pq(p, q)
    assert T.shape == (5, 7, 4, 4)
    assert invert_transform(T).shape == (5, 7, 4, 4)
    assert euler_xyz_from_matrix(T[..., :3, :3]).shape == (5, 7, 3)


def _scipy_cases(seed: int, n: int = 4000) -> tuple[np.ndarray, np.ndarray]:
    """Random quaternions (any norm) with the special ones, and their matrices, some perturbed."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    q = rng.normal(size=(n, 4))
    s = np.sqrt(0.5)
    q[:9] = [[0, 0, 0, 1], [1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, -2],
             [0.5, 0.5, 0.5, 0.5], [0, s, 0, s], [0, -s, 0, s], [1e-9, 0, 0, 1]]  # fmt: skip
    R = Rotation.from_quat(q).as_matrix()
    bent = rng.random(n) < 0.3  # not orthogonal: from_matrix's SVD branch
    R[bent] += rng.normal(scale=1e-6, size=(int(bent.sum()), 3, 3))
    return q, R


def test_conversions_give_scipys_rotation_bits() -> None:
    import warnings

    from scipy.spatial.transform import Rotation

    q, R = _scipy_cases(16)
    assert np.array_equal(matrix_from_quat(q), Rotation.from_quat(q).as_matrix())
    assert np.array_equal(quat_from_matrix(R), canonical_quat(Rotation.from_matrix(R).as_quat()))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the half turns about y are gimbal locks
        expected = Rotation.from_matrix(R).as_euler("XYZ")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert np.array_equal(euler_xyz_from_matrix(R), expected)
    assert caught, "the gimbal-lock warning of scipy is kept"
    e = np.random.default_rng(1).uniform(-4.0, 4.0, size=(4000, 3))
    e[:2] = [[0.3, np.pi / 2, -1.0], [0.0, 0.0, 0.0]]
    assert np.array_equal(matrix_from_euler_xyz(e), Rotation.from_euler("XYZ", e).as_matrix())


def test_slerp_follows_scipys_slerp() -> None:
    from scipy.spatial.transform import Rotation, Slerp

    q, R = _scipy_cases(5, n=400)
    s = np.linspace(0.0, 1.0, 23)
    for k in range(0, 400, 2):
        ends = Rotation.from_quat(q[k : k + 2])
        expected = Slerp([0.0, 1.0], ends)(s).as_matrix()
        # scipy's compiled as_rotvec rounds otherwise: a few units of the last place
        np.testing.assert_allclose(slerp_quat_matrices(q[k], q[k + 1], s), expected, atol=4e-15)
        ends_m = Rotation.from_matrix(R[k : k + 2])
        expected = Slerp([0.0, 1.0], ends_m)(s).as_matrix()
        np.testing.assert_allclose(slerp_matrices(R[k], R[k + 1], s), expected, atol=4e-15)
    R0, R1 = matrix_from_quat(q[10]), matrix_from_quat(q[11])
    ends = slerp_matrices(R0, R1, np.array([0.0, 1.0]))
    np.testing.assert_allclose(ends, np.stack([R0, R1]), atol=1e-14)
