"""The gripper frame a hand demonstrates: the thesis's frame where the fingers are open,
kept continuous by the palm where they close."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from handlfd.mapping import (
    angular_speed,
    palm_frame_from_keypoints,
    tcp_frame_from_hand,
    tcp_frame_from_keypoints,
)
from handlfd.synth.hand_model import HandModel

ANGLE_ATOL_RAD = 1e-9
RATE_HZ = 30.0


def _hand(u: np.ndarray, turn_deg_s: float = 20.0, noise_m: float = 0.0, seed: int = 0):  # type: ignore[no-untyped-def]
    """A hand closing along grip parameters ``u`` while the palm turns slowly about z."""
    hand = HandModel(scale=1.0)
    kp = hand.keypoints_palm(u)
    t = np.arange(u.size) / RATE_HZ
    turn = Rotation.from_euler("z", turn_deg_s * t[:, None], degrees=True).as_matrix()
    R = turn @ np.diag([1.0, -1.0, -1.0])
    world = np.einsum("nij,nkj->nki", R, kp) + np.array([0.3, 0.0, 0.2])
    if noise_m:
        world = world + np.random.default_rng(seed).normal(0.0, noise_m, world.shape)
    return t, world


def _thesis(kp: np.ndarray) -> np.ndarray:
    return tcp_frame_from_keypoints(kp[:, 5], kp[:, 8], kp[:, 4])[1]


def test_open_fingers_give_the_thesis_frame() -> None:
    _, kp = _hand(np.linspace(0.0, 0.3, 60))  # wide open: thumb-index 6-9 cm
    p, R, aperture = tcp_frame_from_hand(kp)
    p0, R0, a0 = tcp_frame_from_keypoints(kp[:, 5], kp[:, 8], kp[:, 4])
    np.testing.assert_allclose(p, p0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(aperture, a0, rtol=0, atol=1e-12)
    cos = (np.trace(np.einsum("nji,njk->nik", R, R0), axis1=1, axis2=2) - 1) / 2
    assert np.all(np.arccos(np.clip(cos, -1, 1)) < 1e-6)
    # A proper rotation everywhere.
    np.testing.assert_allclose(
        np.einsum("nji,njk->nik", R, R), np.broadcast_to(np.eye(3), R.shape), atol=1e-9
    )
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-9)


def test_closing_fingers_do_not_spin_the_frame() -> None:
    # Open, then closed to the hand's smallest aperture for two seconds, with 3 mm noise.
    u = np.concatenate([np.zeros(30), np.linspace(0, 1, 30), np.ones(60)])
    t, kp = _hand(u, noise_m=0.003, seed=1)
    closed = slice(70, 120)
    ours = angular_speed(t, tcp_frame_from_hand(kp)[1])[closed]
    thesis = angular_speed(t, _thesis(kp))[closed]
    palm = angular_speed(t, palm_frame_from_keypoints(kp))[closed]
    # The thesis frame follows the noise of a 1-2 cm opening; the palm does not care.
    assert np.sqrt(np.mean(thesis**2)) > 2.0 * np.sqrt(np.mean(palm**2))
    assert np.sqrt(np.mean(ours**2)) < 1.2 * np.sqrt(np.mean(palm**2))
    assert np.max(ours) < 0.5 * np.max(thesis)


def test_crossing_fingertips_do_not_flip_the_frame() -> None:
    u = np.concatenate([np.zeros(20), np.linspace(0, 1, 40), np.ones(40)])
    t, kp = _hand(u)
    # Thumb and index tips cross over while closed: the opening direction turns round.
    mid = 0.5 * (kp[:, 4] + kp[:, 8])
    d = 0.5 * (kp[:, 8] - kp[:, 4])
    flip = np.arange(u.size) >= 80
    kp[flip, 8], kp[flip, 4] = mid[flip] - d[flip], mid[flip] + d[flip]
    step_ours = np.degrees(angular_speed(t, tcp_frame_from_hand(kp)[1]) / RATE_HZ)
    step_thesis = np.degrees(angular_speed(t, _thesis(kp)) / RATE_HZ)
    assert step_thesis.max() > 150.0  # the thesis frame turns round on the spot
    assert step_ours.max() < 5.0


def test_without_a_palm_it_is_the_thesis_frame() -> None:
    _, kp = _hand(np.linspace(0.0, 1.0, 40))
    kp[:, [9, 13, 17]] = np.nan  # middle, ring and little MCPs never seen (only B, I, T)
    _, R, _ = tcp_frame_from_hand(kp)
    R0 = _thesis(kp)
    ok = np.all(np.isfinite(R0.reshape(len(R0), -1)), axis=1)
    np.testing.assert_allclose(R[ok], R0[ok], rtol=0, atol=ANGLE_ATOL_RAD)
