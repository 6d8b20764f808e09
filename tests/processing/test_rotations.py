"""Orientation tools: sign continuity, averages, alignment, reference frame, Euler output."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from handlfd.processing.align import nearest_observation
from handlfd.processing.rotations import (
    average_quat,
    euler_xyz_continuous,
    quat_angle,
    quat_continuity,
    robust_average_quat,
    smooth_orientation,
)


def test_quat_continuity_removes_sign_flips() -> None:
    rng = np.random.default_rng(0)
    q = Rotation.from_rotvec(np.linspace([0, 0, 0], [0, 0, 3.0], 200)).as_quat()
    flipped = q * rng.choice([-1.0, 1.0], (200, 1))
    flipped[50] = np.nan
    out = quat_continuity(flipped)
    ok = np.all(np.isfinite(out), axis=1)
    assert np.all(np.sum(out[ok][1:] * out[ok][:-1], axis=1) > 0)
    np.testing.assert_allclose(np.abs(np.sum(out[ok] * q[ok], axis=1)), 1.0, atol=1e-12)


def test_average_and_robust_average() -> None:
    rng = np.random.default_rng(1)
    mean = Rotation.from_rotvec([0.3, -0.2, 1.0])
    noise = Rotation.from_rotvec(rng.normal(0, np.radians(1.0), (100, 3)))
    q = (mean * noise).as_quat() * rng.choice([-1.0, 1.0], (100, 1))
    assert np.degrees(quat_angle(average_quat(q), mean.as_quat())) < 0.5
    bad = (mean * Rotation.from_rotvec(rng.normal(0, 1, (15, 3)))).as_quat()
    est, inlier = robust_average_quat(np.vstack([q, bad]))
    assert np.degrees(quat_angle(est, mean.as_quat())) < 0.5
    assert inlier[:100].mean() > 0.95 and inlier[100:].mean() < 0.3


def test_euler_output_is_unwrapped_and_smoothing_keeps_nan() -> None:
    # A rotation about x through +-pi: raw Euler angles jump by 2 pi (thesis fig. 3.6).
    a = np.linspace(2.8, 3.6, 50)
    R = Rotation.from_euler("XYZ", np.stack([a, np.zeros(50), np.zeros(50)], 1)).as_matrix()
    e = euler_xyz_continuous(R)
    assert np.max(np.abs(np.diff(e[:, 0]))) < 0.1
    np.testing.assert_allclose(e[:, 0], a, atol=1e-9)
    t = np.arange(50) / 30
    q = Rotation.from_matrix(R).as_quat()
    q[10] = np.nan
    out = smooth_orientation(t, q, 3.0)
    assert np.isnan(out[10]).all() and np.isfinite(out[11]).all()


def test_nearest_observation_respects_the_gap_limit() -> None:
    t_obs = np.array([0.0, 0.1, 0.2, np.nan, 2.0])
    idx, ok = nearest_observation(np.array([0.04, 0.16, 1.0, 1.95, 3.0]), t_obs, 0.1)
    assert list(idx[ok]) == [0, 2, 4]
    assert list(ok) == [True, True, False, True, False]
