"""The hand model's parts: rigid palm fits, the deformation test in the palm frame, and
the shape's principal-component shrinkage."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from handlfd.processing.hand_shape import kabsch, palm_frames, shrink_shape, temporal_outliers
from handlfd.synth.hand_model import HandModel

POS_ATOL_M = 1e-9


def _hand(n: int = 90, rate: float = 30.0, grip: np.ndarray | None = None):  # type: ignore[no-untyped-def]
    u = np.full(n, 0.3) if grip is None else grip
    kp = HandModel().keypoints_palm(u)
    t = np.arange(n) / rate
    R = Rotation.from_euler("zyx", np.stack([0.8 * t, 0.3 * np.sin(t), 0.1 * t], 1)).as_matrix()
    o = np.stack([0.3 + 0.05 * t, 0.02 * t, 0.2 - 0.03 * t], 1)
    return t, np.einsum("nij,nkj->nki", R, kp) + o[:, None], R, o


def test_kabsch_recovers_a_rigid_motion_and_ignores_zero_weights() -> None:
    rng = np.random.default_rng(3)
    A = rng.normal(0.0, 0.05, (6, 3))
    R = Rotation.random(20, random_state=4).as_matrix()
    o = rng.normal(0.0, 0.3, (20, 3))
    B = np.einsum("nij,mj->nmi", R, A) + o[:, None]
    w = np.ones((20, 6))
    B[:, 5] += 0.5  # an outlier, weighted out
    w[:, 5] = 0.0
    R_fit, o_fit = kabsch(A, B, w)
    np.testing.assert_allclose(R_fit, R, rtol=0, atol=1e-9)
    np.testing.assert_allclose(o_fit, o, rtol=0, atol=POS_ATOL_M)
    np.testing.assert_allclose(np.linalg.det(R_fit), 1.0, atol=1e-12)


def test_palm_frames_follow_the_palm_and_drop_a_displaced_point() -> None:
    t, kp, R, _ = _hand()
    kp[40, 9] += np.array([0.0, 0.04, 0.0])  # middle MCP 4 cm off in one sample
    frames = palm_frames(kp)
    assert frames is not None and frames.rejected >= 1
    # The palm frame turns as the hand does (its own axes are the template's).
    rel = np.einsum("nji,njk->nik", R, frames.R)
    np.testing.assert_allclose(rel, np.broadcast_to(rel[0], rel.shape), atol=1e-9)


def test_a_palm_half_displaced_takes_the_half_its_neighbours_agree_with() -> None:
    t, kp, R, _ = _hand()
    clean = kp.copy()
    # Index, ring and little MCP displaced 5-8 cm in one sample (a deformed estimate):
    # three of the six palm points fit many wrong poses within 2 cm; the samples beside
    # it say which three are the palm.
    kp[40, [5, 13, 17]] += np.array([[0.07, -0.03, 0.0], [0.0, 0.05, 0.03], [-0.04, 0.0, 0.06]])
    # Four of six off: no pose rather than a guess.
    kp[60, [1, 5, 9, 13]] += np.array(
        [[0.0, 0.06, 0.03], [0.05, 0.0, -0.04], [-0.06, 0.03, 0.0], [0.0, -0.05, 0.05]]
    )
    frames = palm_frames(kp)
    assert frames is not None
    assert np.isnan(frames.o[60]).all() and np.isnan(frames.R[60]).all()
    keep = np.arange(90) != 60
    rel = np.einsum("nji,njk->nik", R, frames.R)
    np.testing.assert_allclose(rel[keep], np.broadcast_to(rel[0], rel[keep].shape), atol=1e-9)
    placed = np.einsum("nij,mj->nmi", frames.R, frames.template) + frames.o[:, None]
    np.testing.assert_allclose(placed[keep], clean[keep][:, list(frames.palm)], atol=1e-9)
    assert frames.rejected == 3 + 6  # the displaced three of sample 40, all six of 60


def test_the_temporal_test_finds_a_burst_but_not_fingers_closing() -> None:
    grip = np.concatenate([np.zeros(30), np.linspace(0, 1, 15), np.ones(45)])  # 0.5 s closing
    t, kp, _, _ = _hand(grip=grip)
    frames = palm_frames(kp)
    assert frames is not None
    local = np.einsum("nji,nkj->nki", frames.R, kp - frames.o[:, None])
    assert not temporal_outliers(t, local, 0.025).any()  # a real finger motion stays
    burst = local.copy()
    burst[60:66, [3, 4]] += np.array([0.05, -0.03, 0.02])  # thumb IP and tip, 0.2 s
    flagged = temporal_outliers(t, burst, 0.025)
    assert flagged[60:66, [3, 4]].all() and flagged.sum() == 12


def test_shrinkage_removes_noise_and_keeps_a_brief_real_motion() -> None:
    rng = np.random.default_rng(5)
    n, keypoints = 400, [2, 3, 4, 6, 7, 8]
    true = np.zeros((n, 21, 3))
    true[200:240, [4, 8], 0] = 0.02  # one brief closing of thumb and index tips, 2 cm
    noise = 0.002
    shape = true + rng.normal(0.0, noise, true.shape)
    out = shrink_shape(shape, keypoints, np.full(3 * len(keypoints), noise))
    err_in = np.abs(shape[:, keypoints] - true[:, keypoints]).mean()
    err_out = np.abs(out[:, keypoints] - true[:, keypoints]).mean()
    assert err_out < 0.6 * err_in  # the noise is mostly gone
    kept = out[200:240, 4, 0].mean() - out[:200, 4, 0].mean()
    assert kept > 0.015  # the motion is not
