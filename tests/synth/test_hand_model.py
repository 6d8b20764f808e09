"""The kinematic hand: constant bones, monotone aperture, exact TCP placement."""

from __future__ import annotations

import numpy as np
import pytest

from handlfd.geometry import angle_between_rotations, matrix_from_quat, transform_from_pq
from handlfd.mapping import tcp_frame_from_keypoints
from handlfd.recording.format import HAND_BONES
from handlfd.synth.hand_model import HandModel


@pytest.mark.parametrize("scale", [0.85, 1.0, 1.15])
def test_aperture_is_monotone_and_covers_the_levels(scale) -> None:
    hand = HandModel(scale)
    u = np.linspace(0, 1, 401)
    a = hand.aperture(u)
    assert np.all(np.diff(a) < 0)
    lo, hi = hand.aperture_range()
    assert lo < 0.012 and hi > 0.085  # closed on nothing ... open
    assert lo < 0.068 < hi  # holding a 6 cm cube
    target = np.linspace(lo + 1e-3, hi - 1e-3, 50)
    np.testing.assert_allclose(hand.aperture(hand.grip_from_aperture(target)), target, atol=2e-5)


def test_keypoints_for_tcp_places_the_hand_frame_exactly() -> None:
    rng = np.random.default_rng(3)
    hand = HandModel(1.05, other_curl=0.5)
    q = rng.normal(size=(20, 4))
    T = transform_from_pq(rng.uniform(-0.5, 0.5, (20, 3)), q)
    a = rng.uniform(0.015, 0.1, 20)
    kp = hand.keypoints_for_tcp(T, a)
    p, R, ap = tcp_frame_from_keypoints(kp[:, 5], kp[:, 8], kp[:, 4])
    np.testing.assert_allclose(p, T[:, :3, 3], atol=1e-12)
    assert angle_between_rotations(R, T[:, :3, :3]).max() < 1e-7
    np.testing.assert_allclose(ap, a, atol=2e-5)
    lengths = np.stack([np.linalg.norm(kp[:, i] - kp[:, j], axis=1) for i, j in HAND_BONES], 1)
    assert np.ptp(lengths, axis=0).max() < 1e-9
    # The index MCP lies behind the TCP along the approach axis.
    back = np.einsum("nij,nj->ni", np.swapaxes(R, 1, 2), kp[:, 5] - p)
    assert np.all(back[:, 2] < -0.05)
    assert matrix_from_quat(q).shape == (20, 3, 3)
