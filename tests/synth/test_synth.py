"""The virtual demonstrator: labels obey grammar and boundary rules; data match the truth."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from handlfd.errors import HandlfdError
from handlfd.geometry import angle_between_rotations, apply_transform, matrix_from_quat
from handlfd.mapping import tcp_frame_from_keypoints
from handlfd.recording.format import HAND_BONES, INDEX_MCP, INDEX_TIP, THUMB_TIP
from handlfd.skills import default_skill_config
from handlfd.synth import SCENARIOS, noise_preset, parse_sequence, synthesize
from handlfd.synth.demonstrator import CUBE_SIZE_M
from tests.conftest import synth_cached

SEEDS = (1, 2, 3)
RATES = (4.0, 12.0, 30.0)
CASES = [(sc, seed, rate) for sc in SCENARIOS for seed, rate in zip(SEEDS, RATES, strict=True)]

RISE_MIN_M = 0.03  # every rise lifts the hand at least 3 cm
MONOTONE_TOL_M = 1e-9


def _samples(demo, seg):
    t = demo.truth.t
    return np.flatnonzero((t >= seg.start) & (t <= seg.end))


def _z_at(demo, times):
    """True TCP height at any time, from the continuous-time motion."""
    return demo.demonstrator.position(times)[:, 2]


@pytest.mark.parametrize(("scenario", "seed", "rate"), CASES)
def test_labels_obey_grammar_and_cover_the_hand_stream(scenario, seed, rate) -> None:
    demo = synth_cached(scenario, seed, "realistic", rate)
    config = default_skill_config()
    assert config.sequence_problem(list(demo.labels.skills)) is None
    segs = demo.labels.segments
    assert segs[0].start == demo.recording.hand_t[0]
    assert segs[-1].end == demo.recording.hand_t[-1]
    for a, b in itertools.pairwise(segs):
        assert a.end == b.start
        assert b.end > b.start


@pytest.mark.parametrize(("scenario", "seed", "rate"), CASES)
def test_boundary_rules(scenario, seed, rate) -> None:
    demo = synth_cached(scenario, seed, "clean", rate)
    truth = demo.truth
    fine_t = np.linspace(truth.t[0], truth.t[-1], 4000)
    z_fine = _z_at(demo, fine_t)
    ids = list(truth.object_ids)
    for seg in demo.labels:
        inside = (fine_t >= seg.start) & (fine_t <= seg.end)
        z = z_fine[inside]
        if seg.skill in ("move_with", "move_to"):
            assert z[-1] - z[0] > RISE_MIN_M, f"{seg.skill} must rise"
            assert np.all(np.diff(z) >= -1e-6), f"{seg.skill} never descends"
        else:  # approaches never rise: rises are move_to / move_with only
            assert np.max(np.diff(z)) <= 1e-6, f"{seg.skill} rises"
        # The held state at the segment's end.
        after = np.searchsorted(truth.t, seg.end, side="right")
        before = np.searchsorted(truth.t, seg.end, side="left") - 1
        if seg.skill == "pick_up":
            if after < truth.t.size:
                assert truth.held[after] == seg.object, "pick_up ends with the object held"
            assert truth.held[max(before - 1, 0)] == -1
        if seg.skill in ("place", "stack"):
            k = ids.index(seg.object)
            if after < truth.t.size:
                assert truth.held[after] == -1
            rest_z = truth.p_ref_obj[min(after, truth.t.size - 1), k, 2]
            expected = CUBE_SIZE_M if seg.skill == "place" else 2 * CUBE_SIZE_M
            assert rest_z == pytest.approx(expected, abs=1e-6)
        if seg.skill == "move_with":
            idx = _samples(demo, seg)
            assert np.all(truth.held[idx[1:-1]] == seg.object)


@pytest.mark.parametrize("scenario", list(SCENARIOS))
def test_objects_follow_the_hand_only_when_held_or_pushed(scenario) -> None:
    demo = synth_cached(scenario, 4, "clean", 30.0)
    truth = demo.truth
    for k, obj in enumerate(truth.object_ids):
        held = truth.held == obj
        rel = truth.p_ref_obj[:, k] - truth.p_ref_tcp
        if held.sum() > 2:
            # Rigidly carried: constant offset in the TCP frame.
            R = matrix_from_quat(truth.q_ref_tcp[held])
            local = np.einsum("nji,nj->ni", R, rel[held])
            assert np.ptp(local, axis=0).max() < 1e-6
        pushed = any(s.skill == "push" and s.object == obj for s in demo.labels)
        moved = np.linalg.norm(truth.p_ref_obj[-1, k] - truth.p_ref_obj[0, k])
        handled = (
            held.any()
            or pushed
            or any(s.skill == "push" and s.object in truth.object_ids for s in demo.labels)
        )
        if not handled:
            assert moved < 1e-9
        # Objects stand upright whenever they are not held.
        up = matrix_from_quat(truth.q_ref_obj[~held, k])[:, :, 2]
        assert np.all(up[:, 2] > 1 - 1e-9)


def test_push_moves_the_object_and_locate_does_not() -> None:
    demo = synth_cached("scenario2", 7, "clean", 30.0)
    truth = demo.truth
    for seg in demo.labels:
        if seg.skill not in ("push", "locate"):
            continue
        k = list(truth.object_ids).index(seg.object)
        i0, i1 = _samples(demo, seg)[[0, -1]]
        moved = np.linalg.norm(truth.p_ref_obj[i1, k, :2] - truth.p_ref_obj[i0, k, :2])
        if seg.skill == "push":
            assert 0.04 < moved < 0.13
            # While the object glides the hand moves with it, in contact, in its direction.
            d_obj = np.diff(truth.p_ref_obj[:, k, :2], axis=0)
            d_hand = np.diff(truth.p_ref_tcp[:, :2], axis=0)
            moving = np.linalg.norm(d_obj, axis=1) > 1e-4
            assert moving.sum() > 5
            cos = np.sum(d_obj[moving] * d_hand[moving], axis=1) / (
                np.linalg.norm(d_obj[moving], axis=1) * np.linalg.norm(d_hand[moving], axis=1)
            )
            assert cos.min() > 0.99
            gap = np.linalg.norm(
                truth.p_ref_tcp[1:][moving, :2] - truth.p_ref_obj[1:, k][moving, :2], axis=1
            )
            assert gap.max() < 0.05
        else:
            assert moved < 1e-9
            # The hand passes over the object, close above it.
            idx = _samples(demo, seg)
            horizontal = np.linalg.norm(
                truth.p_ref_tcp[idx, :2] - truth.p_ref_obj[idx, k, :2], axis=1
            )
            assert horizontal.min() < 0.02


@pytest.mark.parametrize("noise", ["clean", "realistic", "harsh"])
def test_camera_frame_data_give_back_the_truth(noise) -> None:
    demo = synth_cached("scenario3", 9, noise, 15.0)
    rec, truth = demo.recording, demo.truth
    kp_ref = apply_transform(truth.T_ref_cam, rec.keypoints)
    err = np.linalg.norm(kp_ref - truth.keypoints_ref, axis=-1)
    finite = np.isfinite(err)
    model = noise_preset(noise)
    if noise == "clean":
        assert finite.all()
        assert err.max() < 1e-9
    else:
        sigma = np.sqrt(
            2 * model.keypoint_sigma_m**2
            + model.keypoint_depth_sigma_m**2
            + 6 * model.hand_offset_sigma_m**2
        )
        assert np.median(err[finite]) < 1.5 * sigma
        assert np.median(err[finite]) > 0.3 * sigma  # the noise is really there
    # Markers: observed poses, back in the reference frame, match the true object poses.
    for k, obj in enumerate(truth.object_ids):
        seen = rec.frame_seen[:, obj]
        p_ref = apply_transform(truth.T_ref_cam, rec.frame_p[seen, obj])
        t_seen = rec.frame_t[seen, obj]
        # Compare where the object rests (truth is sampled at hand times).
        resting = truth.held == -1
        true_p = np.stack(
            [np.interp(t_seen, truth.t[resting], truth.p_ref_obj[resting, k, d]) for d in range(3)],
            axis=1,
        )
        moving_near = np.interp(t_seen, truth.t, (truth.held == obj).astype(float)) > 0
        e = np.linalg.norm(p_ref - true_p, axis=1)[~moving_near]
        if noise == "clean":
            assert np.median(e) < 2e-3  # interpolation of the truth between hand samples
        else:
            bound = 3 * model.marker_depth_sigma_m + model.oscillation_amplitude_m[1]
            assert np.median(e) < bound
    # Reference marker: the identity in the reference frame.
    seen0 = rec.frame_seen[:, 0]
    p0 = apply_transform(truth.T_ref_cam, rec.frame_p[seen0, 0])
    limit = (
        1e-5
        if noise == "clean"
        else 3 * model.marker_depth_sigma_m + model.oscillation_amplitude_m[1]
    )
    assert np.median(np.linalg.norm(p0, axis=1)) < limit


def test_truth_tcp_is_the_hand_frame_of_the_true_keypoints() -> None:
    demo = synth_cached("scenario1", 5, "clean", 15.0)
    truth = demo.truth
    kp = truth.keypoints_ref
    p, R, a = tcp_frame_from_keypoints(kp[:, INDEX_MCP], kp[:, INDEX_TIP], kp[:, THUMB_TIP])
    np.testing.assert_allclose(p, truth.p_ref_tcp, atol=1e-9, rtol=0)
    ang = angle_between_rotations(R, matrix_from_quat(truth.q_ref_tcp))
    assert ang.max() < 1e-6
    np.testing.assert_allclose(a, truth.aperture, atol=1e-9, rtol=0)
    # Bone lengths are constant (a real hand), whatever the grip.
    lengths = np.stack([np.linalg.norm(kp[:, i] - kp[:, j], axis=1) for i, j in HAND_BONES], axis=1)
    assert np.ptp(lengths, axis=0).max() < 1e-9


@pytest.mark.parametrize("seed", [1, 2, 3, 4, 5])
def test_aperture_levels(seed) -> None:
    """Open 8-12 cm, on a 6 cm cube about 6.5-7 cm, closed on nothing 1-2 cm."""
    demo = synth_cached("scenario2", seed, "clean", 15.0)
    truth = demo.truth
    meta = demo.meta
    assert 0.08 <= meta["aperture_open_m"] <= 0.12
    assert 0.065 <= meta["aperture_hold_m"] <= 0.071
    assert 0.01 <= meta["aperture_closed_m"] <= 0.021
    for seg in demo.labels:
        idx = _samples(demo, seg)
        if seg.skill == "move_with":
            np.testing.assert_allclose(truth.aperture[idx], meta["aperture_hold_m"], atol=1e-6)
        if seg.skill in ("push", "locate"):
            mid = idx[len(idx) // 2 :]
            assert np.all(truth.aperture[mid] < 0.025)


def test_deterministic_and_seed_dependent() -> None:
    a = synthesize("scenario4", seed=21, noise="harsh", hand_rate_hz=10)
    b = synthesize("scenario4", seed=21, noise="harsh", hand_rate_hz=10)
    c = synthesize("scenario4", seed=22, noise="harsh", hand_rate_hz=10)
    np.testing.assert_array_equal(a.recording.keypoints, b.recording.keypoints)
    np.testing.assert_array_equal(a.recording.frame_q, b.recording.frame_q)
    assert a.labels == b.labels
    assert a.recording.hand_t.shape != c.recording.hand_t.shape or not np.allclose(
        a.recording.hand_t, c.recording.hand_t
    )


@pytest.mark.parametrize("rate", [4.0, 30.0])
def test_hand_rate_and_marker_rate(rate) -> None:
    demo = synth_cached("scenario1", 3, "realistic", rate)
    dt = np.diff(demo.recording.hand_t)
    assert 1 / np.median(dt) == pytest.approx(rate, rel=0.05)
    frame_rows = np.nanmax(demo.recording.frame_t, axis=1)
    assert 1 / np.median(np.diff(frame_rows)) == pytest.approx(30.0, rel=0.05)
    assert min(np.nanmin(demo.recording.frame_t), demo.recording.hand_t[0]) == 0.0


def test_noise_components_switch_off() -> None:
    model = noise_preset("harsh").without("marker_dropouts", "reference_dropouts", "keypoint_nans")
    demo = synthesize("scenario1", seed=2, noise=model)
    rec = demo.recording
    assert rec.frame_seen[:, [0, *demo.truth.object_ids]].all()
    assert np.isfinite(rec.keypoints).all()
    harsh = synthesize("scenario1", seed=2, noise="harsh")
    assert not harsh.recording.frame_seen[:, list(harsh.truth.object_ids)].all()
    with pytest.raises(ValueError, match="unknown noise component"):
        noise_preset("realistic").without("sunshine")


def test_harsh_has_deformation_bursts_and_orientation_outliers() -> None:
    clean = synthesize("scenario1", seed=8, noise="clean", hand_rate_hz=30)
    harsh = synthesize("scenario1", seed=8, noise="harsh", hand_rate_hz=30)
    kp = apply_transform(harsh.truth.T_ref_cam, harsh.recording.keypoints)
    err = np.linalg.norm(kp - harsh.truth.keypoints_ref, axis=-1)
    assert np.nanmax(err) > 0.03  # some keypoints jumped several centimetres
    R_obs = matrix_from_quat(harsh.recording.frame_q[harsh.recording.frame_seen[:, 0], 0])
    R_true = harsh.truth.T_ref_cam[:3, :3].T  # marker 0 is the reference frame: R_cam_ref
    ang = np.degrees(angle_between_rotations(R_obs, np.broadcast_to(R_true, R_obs.shape)))
    assert ang.max() > 15.0
    assert np.median(ang) < 5.0
    assert clean.recording.keypoints.shape[1:] == (21, 3)


def test_sequences_and_expansion() -> None:
    steps = parse_sequence("scenario1")
    assert [s.skill for s in steps] == [
        "pick_up",
        "move_with",
        "place",
        "move_to",
        "pick_up",
        "move_with",
        "stack",
        "move_to",
    ]
    steps = parse_sequence("pick_up@3,move_with,stack@3:5,move_to")
    assert [s.skill for s in steps] == ["pick_up", "move_with", "stack", "move_to"]
    assert steps[2].onto == 5
    demo = synthesize("pick_up@3,stack@3:5", seed=1, objects=[3, 5, 6])
    assert [(s.skill, s.object) for s in demo.labels] == [
        ("pick_up", 3),
        ("move_with", 3),
        ("stack", 3),
        ("move_to", 3),
    ]
    k3, k5 = list(demo.truth.object_ids).index(3), list(demo.truth.object_ids).index(5)
    top, bottom = demo.truth.p_ref_obj[-1, k3], demo.truth.p_ref_obj[-1, k5]
    assert np.linalg.norm(top[:2] - bottom[:2]) < 0.02
    assert top[2] - bottom[2] == pytest.approx(CUBE_SIZE_M, abs=1e-6)


@pytest.mark.parametrize(
    ("sequence", "fragment"),
    [
        ("pick_up,move_to", "may not come after 'pick_up'"),
        ("juggle", "unknown skill 'juggle'"),
        ("pick_up@9", "not in 1..7"),
        ("push@3:4", "only stack takes a second object"),
        ("pick_up,,place", "is empty"),
    ],
)
def test_bad_sequences(sequence, fragment) -> None:
    with pytest.raises(HandlfdError, match=fragment):
        parse_sequence(sequence)


def test_start_with_move_to_starts_low() -> None:
    demo = synthesize("move_to,push@2,move_to", seed=3, noise="clean")
    assert demo.labels.skills == ("move_to", "push", "move_to")
    assert demo.truth.p_ref_tcp[0, 2] < 0.1


def test_hand_size_and_camera_pose_can_be_set_and_leave_the_rest_of_the_seed() -> None:
    """Robustness variants: another hand size, another camera height and tilt; the task,
    layout and demonstrator of the seed stay (so a variant differs in that alone)."""
    base = synthesize("scenario2", seed=77, noise="clean", hand_rate_hz=15)
    other = synthesize(
        "scenario2",
        seed=77,
        noise="clean",
        hand_rate_hz=15,
        hand_scale=0.72,
        camera_distance_m=1.3,
        camera_elevation_deg=22.0,
    )
    assert other.meta["hand_scale"] == 0.72 and base.meta["hand_scale"] != 0.72
    np.testing.assert_allclose(other.truth.p_ref_obj[0], base.truth.p_ref_obj[0])
    assert other.labels.skills == base.labels.skills
    look_at = np.array([0.27, 0.0, 0.05])
    cam = other.truth.T_ref_cam[:3, 3] - look_at
    assert np.linalg.norm(cam) == pytest.approx(1.3)
    assert np.degrees(np.arcsin(cam[2] / np.linalg.norm(cam))) == pytest.approx(22.0)
    # A smaller hand has a smaller span: thumb tip to little finger tip when open.
    span = lambda s: np.linalg.norm(s.truth.keypoints_ref[0, 4] - s.truth.keypoints_ref[0, 20])  # noqa: E731
    assert span(other) < span(base)
    with pytest.raises(HandlfdError, match="hand scale"):
        synthesize("scenario2", seed=77, hand_scale=3.0)
