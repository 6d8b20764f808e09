"""The processing pipeline end to end on synthesized and real data."""

from __future__ import annotations

import numpy as np
import pytest

from handlfd.benches.processing import baseline_process
from handlfd.geometry import matrix_from_quat
from handlfd.mapping import grip_state, track_hand
from handlfd.processing import Demonstration, ProcessingConfig
from handlfd.processing.objects import SOURCE_HAND, SOURCE_RESTING
from handlfd.processing.pipeline import uniform_time_base
from handlfd.processing.quality import errors_against_truth, estimate_of
from handlfd.processing.reference import estimate_reference
from handlfd.processing.rotations import quat_angle
from handlfd.recording import Recording
from handlfd.synth import synthesize
from handlfd.workflow import process
from tests.conftest import synth_cached

MAX_STEP_DEG = 20.0
GAP_FILL_M = 0.02


def _interp(t_new, t, x):
    return np.stack([np.interp(t_new, t, x[:, c]) for c in range(x.shape[1])], axis=1)


def _object_and_truth(demo, syn, marker: int):  # type: ignore[no-untyped-def]
    """The index of ``marker`` in ``demo``, and its true positions at ``demo``'s times."""
    kt = list(syn.truth.object_ids).index(marker)
    return demo.object_index(marker), _interp(demo.t, syn.truth.t, syn.truth.p_ref_obj[:, kt])


@pytest.mark.parametrize("noise", ["realistic", "harsh"])
def test_no_orientation_jumps(noise) -> None:
    for scenario, seed, rate in (("scenario2", 31, 10.0), ("scenario4", 32, 30.0)):
        demo = process(synth_cached(scenario, seed, noise, rate).recording).demonstration
        steps = np.degrees(quat_angle(demo.q_ref_tcp[1:], demo.q_ref_tcp[:-1]))
        assert np.nanmax(steps) < MAX_STEP_DEG
        assert np.nanmax(np.abs(np.diff(demo.euler_ref_tcp, axis=0))) < np.radians(MAX_STEP_DEG)


@pytest.mark.parametrize("noise", ["realistic", "harsh"])
def test_beats_the_plain_baseline_on_unseen_recordings(noise) -> None:
    ours, base = [], []
    for scenario, seed, rate in (
        ("scenario1", 41, 15.0),
        ("scenario3", 42, 10.0),
        ("scenario4", 43, 30.0),
    ):
        syn = synth_cached(scenario, seed, noise, rate)
        demo = process(syn.recording).demonstration
        ours.append(errors_against_truth(estimate_of(demo), syn.truth))
        base.append(errors_against_truth(baseline_process(syn.recording, demo.t), syn.truth))
    for key in ("tcp_median_mm", "tcp_z_angle_median_deg", "object_median_mm", "object_p95_mm"):
        assert np.median([r[key] for r in ours]) < np.median([r[key] for r in base]), key


def _drop(rec: Recording, marker: int, t0: float, t1: float) -> Recording:
    m = (rec.frame_t[:, marker] >= t0) & (rec.frame_t[:, marker] <= t1)
    frame_t, frame_p, frame_q = rec.frame_t.copy(), rec.frame_p.copy(), rec.frame_q.copy()
    frame_t[m, marker] = np.nan
    frame_p[m, marker] = np.nan
    frame_q[m, marker] = np.nan
    mt, mp = rec.marker_t.copy(), rec.marker_p.copy()
    mm = (mt[:, marker] >= t0) & (mt[:, marker] <= t1)
    mt[mm, marker] = np.nan
    mp[mm, marker] = np.nan
    return Recording(
        **{
            **rec.__dict__,
            "frame_t": frame_t,
            "frame_p": frame_p,
            "frame_q": frame_q,
            "marker_t": mt,
            "marker_p": mp,
        }
    )


def test_two_second_gaps_are_filled_resting_and_carried() -> None:
    model_seed = 51
    syn = synthesize("scenario1", seed=model_seed, noise="realistic", hand_rate_hz=15)
    truth = syn.truth
    carry = [s for s in syn.labels if s.skill == "move_with"][0]
    carried = carry.object
    resting = [
        int(i) for i in truth.object_ids if i != carried and all(s.object != i for s in syn.labels)
    ][0]
    mid = 0.5 * (carry.start + carry.end)
    rec = _drop(syn.recording, carried, mid - 1.0, mid + 1.0)  # lost while carried
    rec = _drop(rec, resting, 2.0, 4.0)  # lost while resting
    demo = process(rec).demonstration
    for obj, (t0, t1), source in (
        (carried, (mid - 1.0, mid + 1.0), SOURCE_HAND),
        (resting, (2.0, 4.0), SOURCE_RESTING),
    ):
        k = demo.object_index(obj)
        kt = list(truth.object_ids).index(obj)
        sel = (truth.t > t0) & (truth.t < t1)
        est = _interp(truth.t[sel], demo.t, demo.p_ref_obj[:, k])
        err = np.linalg.norm(est - truth.p_ref_obj[sel, kt], axis=1)
        assert err.max() < GAP_FILL_M, (obj, err.max())
        in_gap = (demo.t > t0 + 0.3) & (demo.t < t1 - 0.3)
        assert np.mean(demo.obj_source[in_gap, k] == source) > 0.8
        assert not demo.obj_observed[in_gap, k].any()


def test_reference_frame_is_robust_to_flipped_marker_poses() -> None:
    syn = synth_cached("scenario3", 61, "clean", 15.0)
    rec = syn.recording
    q = rec.frame_q.copy()
    seen = np.flatnonzero(rec.frame_seen[:, 0])
    rng = np.random.default_rng(0)
    bad = rng.choice(seen, size=len(seen) // 5, replace=False)
    from scipy.spatial.transform import Rotation

    q[bad, 0] = (Rotation.from_quat(q[bad, 0]) * Rotation.from_rotvec([0.8, 0, 0])).as_quat()
    ref = estimate_reference(Recording(**{**rec.__dict__, "frame_q": q}))
    R_true = syn.truth.T_ref_cam[:3, :3]
    ang = np.degrees(np.arccos((np.trace(ref.T_ref_cam[:3, :3].T @ R_true) - 1) / 2))
    assert ang < 0.5
    assert ref.n_outliers >= len(bad) * 0.9
    np.testing.assert_allclose(ref.T_ref_cam[:3, 3], syn.truth.T_ref_cam[:3, 3], atol=2e-3)


def test_demonstration_arrays_and_round_trip(tmp_path) -> None:
    syn = synth_cached("scenario2", 71, "realistic", 10.0)
    demo = process(syn.recording).demonstration
    T, K = demo.t.size, demo.object_ids.size
    assert np.allclose(np.diff(demo.t), 1 / 30)
    assert demo.p_ref_tcp.shape == (T, 3) and demo.q_ref_tcp.shape == (T, 4)
    assert demo.features.shape == (T, 8) and list(demo.feature_names)[0] == "hand_speed"
    np.testing.assert_allclose(np.linalg.norm(demo.q_ref_tcp, axis=1), 1.0, atol=1e-9)
    assert demo.grip_closed.dtype == bool and demo.obj_observed.shape == (T, K)
    path = tmp_path / "demonstration.npz"
    demo.save(path)
    back = Demonstration.load(path)
    for name in demo.__dataclass_fields__:
        np.testing.assert_array_equal(getattr(back, name), getattr(demo, name))
    with np.load(path, allow_pickle=False) as data:  # readable by any tool, no pickles
        assert {
            "t",
            "p_ref_tcp",
            "q_ref_tcp",
            "euler_ref_tcp",
            "aperture",
            "grip_closed",
            "object_ids",
            "p_ref_obj",
            "q_ref_obj",
            "obj_observed",
            "features",
            "feature_names",
            "hand_fast",
        } <= set(data.files)
        older = {k: data[k] for k in data.files if k != "hand_fast"}
    # A demonstration.npz written before the hand's fast motion was kept reads; it is not
    # known there (NaN), not zeros that look like a still hand.
    np.savez(tmp_path / "older.npz", **older)
    old = Demonstration.load(tmp_path / "older.npz")
    assert old.hand_fast.shape == (T, 3) and np.isnan(old.hand_fast).all()
    np.testing.assert_array_equal(old.p_ref_tcp, demo.p_ref_tcp)


def test_grip_state_has_hysteresis() -> None:
    rng = np.random.default_rng(3)
    a = np.concatenate([np.full(100, 0.09), np.full(100, 0.068), np.full(100, 0.09)])
    noisy = a + rng.normal(0, 0.002, a.size)
    closed = grip_state(noisy, 0.005)
    assert np.count_nonzero(np.diff(closed.astype(int))) == 2


def test_features_follow_the_demonstration() -> None:
    syn = synth_cached("scenario1", 81, "realistic", 15.0)
    demo = process(syn.recording).demonstration
    rise = demo.feature("tcp_rise_fall")
    moving = demo.feature("moving_object")
    for seg in syn.labels:
        sel = (demo.t > seg.start + 0.15) & (demo.t < seg.end - 0.15)
        if not sel.any():
            continue
        if seg.skill in ("move_with", "move_to"):
            assert np.mean(rise[sel] > 0) > 0.6, seg
        if seg.skill == "move_with":
            assert np.mean(moving[sel] == seg.object) > 0.7, seg
        if seg.skill == "pick_up":
            early = (demo.t > seg.start) & (demo.t < seg.start + 0.5 * seg.duration)
            assert np.mean(moving[early] == seg.object) < 0.2, seg
    # The approach axis of the TCP of a top-down grasp points down.
    grasp_end = [s.end for s in syn.labels if s.skill == "pick_up"][0]
    i = np.searchsorted(demo.t, grasp_end)
    assert matrix_from_quat(demo.q_ref_tcp[i])[2, 2] < -0.8


def test_tcp_in_object_uses_the_objects_real_up_axis() -> None:
    from scipy.spatial.transform import Rotation

    from handlfd.features.features import _upright_frames

    # A cube lying on its side: marker z horizontal, marker y up.
    q = Rotation.from_euler("x", -90, degrees=True).as_quat()[None, None]
    F = _upright_frames(q)[0, 0]
    np.testing.assert_allclose(F[:, 2], [0, 0, 1], atol=1e-12)


def test_hand_only_tracking_on_real_fpha_skeletons(shared_data) -> None:
    """Real estimator noise (FPHA, Garcia-Hernando et al. 2018, research use)."""
    from handlfd.mapping import tcp_frame_from_keypoints
    from handlfd.recording.fpha import read_fpha_skeleton

    files = sorted((shared_data / "fpha").rglob("skeleton.txt"))
    assert len(files) >= 5
    for path in files:
        t, kp = read_fpha_skeleton(path)
        grid = uniform_time_base(t[0], t[-1], 30.0)
        _, p, q, R, a = track_hand(t, kp, grid, ProcessingConfig())
        steps = np.degrees(quat_angle(q[1:], q[:-1]))
        assert np.nanmax(steps) < MAX_STEP_DEG, path
        _, _, raw_a = tcp_frame_from_keypoints(kp[:, 5], kp[:, 8], kp[:, 4])
        a_at = np.interp(t, grid, a)
        assert np.mean(np.abs(a_at - raw_a)) < 0.006, path
        assert np.corrcoef(a_at, raw_a)[0, 1] > 0.6, path


def test_thesis_style_butterworth_filter_is_available_and_sane() -> None:
    syn = synth_cached("scenario1", 91, "realistic", 15.0)
    adaptive = process(syn.recording).demonstration
    butter = process(syn.recording, ProcessingConfig(hand_filter="butterworth")).demonstration
    e_a = errors_against_truth(estimate_of(adaptive), syn.truth)
    e_b = errors_against_truth(estimate_of(butter), syn.truth)
    assert e_b["tcp_median_mm"] < 1.5 * e_a["tcp_median_mm"]
    assert not np.allclose(adaptive.p_ref_tcp, butter.p_ref_tcp)


def test_a_cube_hidden_under_a_stack_to_the_end_stays_where_it_was_seen() -> None:
    """The marker of a cube with another stacked on it is covered until the recording ends.

    Found on a harsh recording (bench seed 40000, 4 Hz): the hand working near it made its
    noisy track look moved, and the unseen end became missing (NaN), which broke the stack.
    """
    syn = synthesize("scenario1", seed=40000, noise="harsh", hand_rate_hz=4)
    stack = [s for s in syn.labels if s.skill == "stack"][0]
    bottom = int(syn.labels.segments[0].object)  # scenario 1 stacks onto the first cube
    demo = process(syn.recording).demonstration
    k, kt = demo.object_index(bottom), list(syn.truth.object_ids).index(bottom)
    after = demo.t > stack.start
    assert not demo.obj_observed[demo.t > stack.end - 1.0, k].all()  # it is hidden
    assert np.all(np.isfinite(demo.p_ref_obj[after, k]))
    truth = _interp(demo.t[after], syn.truth.t, syn.truth.p_ref_obj[:, kt])
    assert np.linalg.norm(demo.p_ref_obj[after, k] - truth, axis=1).max() < GAP_FILL_M


@pytest.mark.parametrize(
    ("scenario", "seed", "rate", "marker"),
    [("scenario1", 46003, 18.0, 2), ("scenario4", 9302, 30.0, 4)],
)
def test_a_cube_moved_while_its_marker_was_lost_follows_the_hand(
    scenario, seed, rate, marker
) -> None:
    """Seen resting at one place, then (after a dropout covering the whole pick, carry and
    set-down) resting at another: it was taken there by the hand. Before, one 'rest' spanned
    both places and its median put the cube at one of them all along (37 cm off here)."""
    syn = synthesize(scenario, seed=seed, noise="harsh", hand_rate_hz=rate)
    demo = process(syn.recording).demonstration
    k, truth = _object_and_truth(demo, syn, marker)
    err = np.linalg.norm(demo.p_ref_obj[:, k] - truth, axis=1)
    assert np.percentile(err, 95) < 0.03 and err.max() < 0.04
    assert (demo.obj_source[:, k] == SOURCE_HAND).any()


def _with_long_dropouts(scenario: str, seed: int):  # type: ignore[no-untyped-def]
    """A recording of the unseen-recordings bench's "long dropouts" condition: realistic
    noise at 15 Hz, markers near the hand lost 0.6 times a second for 1.5 s (at most 5 s)."""
    from dataclasses import replace

    from handlfd.synth import noise_preset

    noise = replace(
        noise_preset("realistic"),
        dropout_rate_near_hand_hz=0.6,
        dropout_mean_s=1.5,
        dropout_max_s=5.0,
    )
    return synthesize(scenario, seed=seed, noise=noise, hand_rate_hz=15)


def _truth_at(syn, kt: int, t: np.ndarray) -> np.ndarray:  # type: ignore[no-untyped-def]
    """The true positions (n, 3) of the truth's object ``kt`` (its index) at times ``t``."""
    return np.stack([np.interp(t, syn.truth.t, syn.truth.p_ref_obj[:, kt, c]) for c in range(3)], 1)


def _final_error(syn, marker: int) -> float:  # type: ignore[no-untyped-def]
    demo = process(syn.recording).demonstration
    k, kt = demo.object_index(marker), list(syn.truth.object_ids).index(marker)
    return float(np.linalg.norm(demo.p_ref_obj[-1, k] - syn.truth.p_ref_obj[-1, kt]))


def test_a_cube_pushed_while_unseen_is_moved_by_the_hand() -> None:
    """Harsh bench seed 46104 (30 Hz): cube 3's marker is lost as the hand comes to push it
    and never seen again. The hand sweeps low through where it stood: it was pushed (it
    stayed where last seen, 7.5 cm from where the push left it, and the push read locate)."""
    syn = synthesize("scenario2", seed=46104, noise="harsh", hand_rate_hz=30)
    assert np.nanmax(syn.recording.frame_t[:, 3]) < 12.0  # never seen after 12 s (of 16)
    assert _final_error(syn, 3) < 0.02


def test_a_cube_lost_as_the_hand_lifts_it_is_carried_until_the_fingers_open() -> None:
    """Harsh noise at 24 Hz, seed 82004: cube 5's marker is lost as the hand lifts it off the
    table (seen 1 cm up) and never seen again; the hand stacks it on cube 1. It stayed on the
    table, 10 cm from the stack, and the pick up, carry and stack read locate, move_to, push.
    The fingers had closed on it: it is carried until they open on the stack."""
    syn = synthesize("scenario1", seed=82004, noise="harsh", hand_rate_hz=24)
    stamps = syn.recording.frame_t[:, 5]
    assert np.nanmax(stamps) < 17.2 < syn.truth.t[-1] - 5  # lost 5 s before the end
    demo = process(syn.recording).demonstration
    k, kt = demo.object_index(5), list(syn.truth.object_ids).index(5)
    assert np.linalg.norm(demo.p_ref_obj[-1, k] - syn.truth.p_ref_obj[-1, kt]) < 0.015
    carry = (demo.t > 17.5) & (demo.t < 19.5)  # lifted and carried over to cube 1
    assert (demo.obj_source[carry, k] == SOURCE_HAND).all()


def test_the_cube_under_a_stack_is_not_carried_by_the_hand_rising_from_it() -> None:
    """Harsh noise at 4 Hz, scenario 1 seed 108000: cube 3 is stacked on cube 7, and cube
    7's marker is lost as the hand rises from the stack, to the recording's end. The TCP was
    2.4 cm above cube 7's top face, round cube 3: the gap was filled as cube 7 picked up
    and carried 8 cm up, and the rise read a pick up of it and a move_with."""
    syn = synthesize("scenario1", seed=108000, noise="harsh", hand_rate_hz=4)
    stamps = syn.recording.frame_t[:, 7]
    assert np.nanmax(stamps) < 17.5 < syn.truth.t[-1] - 0.7  # lost to the end
    assert _final_error(syn, 7) < 0.02


def test_a_cube_lost_while_carried_is_carried_on_through_a_wobble_of_the_fingers() -> None:
    """Harsh noise at 4 Hz, seed 2688000 of the unseen-recordings bench: cube 4's marker is
    lost as the hand lifts it and never seen again; the hand stacks it on cube 6. While
    it is carried the noisy aperture widens 1.1 cm and narrows again: read as the fingers
    opening, the cube was left 13 cm up in mid-air where it was lifted. It is let go where
    the fingers open half way back to how wide they were before they closed on it."""
    syn = synthesize("scenario1", seed=2688000, noise="harsh", hand_rate_hz=4)
    assert np.nanmax(syn.recording.frame_t[:, 4]) < 12.0 < syn.truth.t[-1] - 3.5
    assert _final_error(syn, 4) < 0.02


def test_a_cube_lost_as_the_hand_comes_down_on_it_is_carried_once_the_fingers_close() -> None:
    """Harsh noise at 8 Hz, scenario 1 seed 110001: cube 1's marker is lost at 6.03 s as the
    hand comes down on it, before the fingers close, and never seen again; the hand picks
    it up and stacks it. The fingers were open where the gap began, so nothing said it was
    lifted: it stayed on the table, the pick up read as a locate and the stack as a push of
    the cube beneath."""
    syn = synthesize("scenario1", seed=110001, noise="harsh", hand_rate_hz=8)
    assert np.nanmax(syn.recording.frame_t[:, 1]) < 6.1 < syn.truth.t[-1] - 3.5
    assert _final_error(syn, 1) < 0.02


def test_a_cube_picked_up_unseen_is_taken_from_where_it_was_seen_resting() -> None:
    """Harsh noise at 30 Hz, seed 2991001 of the unseen-recordings bench: cube 2's marker is
    lost for 2.3 s while the hand comes down, grasps and lifts it. The smoothed track beside
    the gap bent 2.4 cm towards where it is seen next, carried; measured from there the
    hand never came within 3 cm of the rest, the gap was left missing and the pick up
    refused ("the hand or its object is not tracked where the segment ends")."""
    syn = synthesize("scenario1", seed=2991001, noise="harsh", hand_rate_hz=30)
    stamps = syn.recording.frame_t[:, 2]
    assert not np.any((stamps > 1.0) & (stamps < 3.7))  # lost from before the grasp
    demo = process(syn.recording).demonstration
    k, kt = demo.object_index(2), list(syn.truth.object_ids).index(2)
    assert np.all(np.isfinite(demo.p_ref_obj[:, k]))
    gap = (demo.t > 1.3) & (demo.t < 3.4)
    truth = _truth_at(syn, kt, demo.t[gap])
    assert np.linalg.norm(demo.p_ref_obj[gap, k] - truth, axis=1).max() < 0.03


def test_a_cube_held_into_a_gap_keeps_its_place_in_the_hand_from_its_last_sighting() -> None:
    """Harsh noise at 12 Hz, scenario 1 seed 108002: the fingers close on cube 1 and its
    marker is lost from 12.14 s to 14.61 s, while the hand lifts it. Its two last sightings
    are 1.9 cm off its rest (noise). The fill from the hand began 0.25 s after them, and the
    smoothed track between bent towards where the cube is seen next, 16 cm up: the resting
    cube went 2 cm up and back before the hand moved, read as a push of it."""
    syn = synthesize("scenario1", seed=108002, noise="harsh", hand_rate_hz=12)
    stamps = syn.recording.frame_t[:, 1]
    assert not np.any((stamps > 12.2) & (stamps < 14.6))  # lost from before the lift
    demo = process(syn.recording).demonstration
    k, kt = demo.object_index(1), list(syn.truth.object_ids).index(1)
    grasp = (demo.t > 11.5) & (demo.t < 13.2)  # at rest in the closing fingers
    truth = _truth_at(syn, kt, demo.t[grasp])
    assert np.linalg.norm(demo.p_ref_obj[grasp, k] - truth, axis=1).max() < GAP_FILL_M


def test_a_cube_lost_in_the_air_and_seen_again_in_the_air_was_carried_across() -> None:
    """Harsh noise at 4 Hz, seed 3088000 of the unseen-recordings bench: cube 6's marker is
    lost 1.7 s while the hand carries it 25 cm, seen rising with the hand before and
    coming down with it after; the noisy hand's estimate puts the hand-to-cube transforms
    either side 4.3 cm apart. Read as pushed (the cube jumped to where it was seen next
    while the hand was still at the pick), the pick up, carry and place read one locate."""
    syn = synthesize("scenario1", seed=3088000, noise="harsh", hand_rate_hz=4)
    stamps = syn.recording.frame_t[:, 6]
    assert not np.any((stamps > 3.65) & (stamps < 5.25))
    demo = process(syn.recording).demonstration
    k, kt = demo.object_index(6), list(syn.truth.object_ids).index(6)
    gap = (demo.t > 3.9) & (demo.t < 5.0)  # inside the gap in the grid
    truth = _truth_at(syn, kt, demo.t[gap])
    assert np.linalg.norm(demo.p_ref_obj[gap, k] - truth, axis=1).max() < 0.04
    assert (demo.obj_source[gap, k] == SOURCE_HAND).all()


def test_a_cube_carried_out_of_sight_rests_where_the_fingers_opened() -> None:
    """Realistic noise at 15 Hz with long dropouts (1.5 s mean), seed 3296301 of the
    unseen-recordings bench, scenario 4: cube 5's marker is lost as the hand carries it
    and never seen again; the hand puts it down, opens the fingers and goes on to push
    cube 7, lower than it put cube 5 down. Carried to where the hand went lowest, cube 5
    ended at the push, 14 cm from where it was put down (the robot put it onto cube 7)."""
    syn = _with_long_dropouts("scenario4", 3296301)
    assert np.nanmax(syn.recording.frame_t[:, 5]) < 9.5  # the place ends at 10.5 s
    assert _final_error(syn, 5) < 0.02


def test_a_cube_lost_as_the_hand_rises_from_it_stays_where_it_was_let_go() -> None:
    """Harsh noise at 18 Hz, seed 52003: cube 6's marker is lost for the last half second,
    as the hand that stacked it and opened its fingers rises. It stays on the stack (the
    fingers had closed on it 2 s before: read as a pick as it was lost, it rose with the
    hand and a pick up and carry were read after the stack)."""
    syn = synthesize("scenario1", seed=52003, noise="harsh", hand_rate_hz=18)
    assert np.nanmax(syn.recording.frame_t[:, 6]) < syn.truth.t[-1] - 0.4
    assert _final_error(syn, 6) < 0.015


def test_a_cube_carried_out_of_sight_to_the_end_is_set_down_where_the_hand_took_it() -> None:
    """Harsh bench seed 46005 (30 Hz): cube 7's marker is lost while the hand carries it to
    the stack and never seen again: it rested 3 cm in the air where last seen."""
    syn = synthesize("scenario1", seed=46005, noise="harsh", hand_rate_hz=30)
    assert _final_error(syn, 7) < 0.015


def test_a_cube_lost_while_being_pushed_follows_the_hand_until_seen_again() -> None:
    """Harsh noise at 4 Hz, seed 88101: cube 5's marker is lost 0.4 s into the push and seen
    again 2.6 s later 11 cm on, at rest. The hand stays beside it and below its top: it was
    pushed (the gap was left missing and the push read as a locate of another cube). Where
    the hand has pushed it to where it is seen at rest, it rests there."""
    syn = synthesize("scenario2", seed=88101, noise="harsh", hand_rate_hz=4)
    demo = process(syn.recording).demonstration
    k, kt = demo.object_index(5), list(syn.truth.object_ids).index(5)
    stamps = syn.recording.frame_t[:, 5]
    assert not np.any((stamps > 25.75) & (stamps < 28.25))  # the marker is not seen
    gap = (demo.t > 25.8) & (demo.t < 28.2)
    assert np.all(np.isfinite(demo.p_ref_obj[gap, k]))
    truth = _truth_at(syn, kt, demo.t[gap])
    err = np.linalg.norm(demo.p_ref_obj[gap, k, :2] - truth[:, :2], axis=1)
    assert np.median(err) < 0.02 and err.max() < 0.04, err
    moving = np.linalg.norm(np.gradient(truth[:, :2], demo.t[gap], axis=0), axis=1) > 0.01
    assert moving.sum() > 0.5 * moving.size
    source = demo.obj_source[gap, k]
    assert (source[moving] == SOURCE_HAND).all()
    assert np.isin(source, [SOURCE_HAND, SOURCE_RESTING]).all()


def test_a_cube_lost_as_the_hand_slows_to_stack_it_is_carried_to_the_stack() -> None:
    """Long dropouts (1.5 s mean, 5 s max), seed 196000: cube 2 is lost 4 s before the end
    as the hand, slowing down, lowers it onto cube 4 (1.2 cm in the last 0.5 s seen). It was
    left in mid-air, 5 cm above the stack."""
    syn = _with_long_dropouts("scenario1", 196000)
    assert np.nanmax(syn.recording.frame_t[:, 2]) < 22.5  # not seen after 22.5 s (of 26.6)
    assert _final_error(syn, 2) < 0.015


def test_a_cube_lost_before_the_hand_comes_down_to_push_it_is_pushed() -> None:
    """Harsh noise at 30 Hz, seed 191300: cube 5's marker is lost as the hand comes down
    beside it from 12 cm above, for the whole 4 s push, and seen again 10 cm on. The gap
    was left missing (no hand beside it at the gap's start) and the push read locate."""
    syn = synthesize("scenario4", seed=191300, noise="harsh", hand_rate_hz=30)
    demo = process(syn.recording).demonstration
    k, kt = demo.object_index(5), list(syn.truth.object_ids).index(5)
    gap = (demo.t > 13.5) & (demo.t < 17.4)
    stamps = syn.recording.frame_t[:, 5]
    assert not np.any((stamps > 13.5) & (stamps < 17.4))  # the marker is not seen
    assert np.all(np.isfinite(demo.p_ref_obj[gap, k]))
    assert (demo.obj_source[gap, k] == SOURCE_HAND).any()
    truth_end = syn.truth.p_ref_obj[np.searchsorted(syn.truth.t, 17.4), kt]
    assert np.linalg.norm(demo.p_ref_obj[gap, k][-1, :2] - truth_end[:2]) < 0.03


def test_a_cube_lost_after_a_carry_filled_from_the_hand_is_carried_to_the_stack() -> None:
    """Harsh noise at 4 Hz, seed 388001: cube 5, carried unseen for 1.5 s (filled from the
    hand), is seen three times and then lost to the end as the hand lowers it onto cube 7.
    Three observations do not show it moving with the hand; its track so far does. It was
    left 5 cm above the stack."""
    syn = synthesize("scenario1", seed=388001, noise="harsh", hand_rate_hz=4)
    assert np.nanmax(syn.recording.frame_t[:, 5]) < 12.3  # not seen after 12.3 s (of 14.5)
    assert _final_error(syn, 5) < 0.015


def test_a_cube_let_go_before_its_marker_is_lost_stays_where_it_was_set_down() -> None:
    """A hand 1.3x the usual size, seed 793000 of the unseen-recordings bench: cube 6 is set
    onto cube 2, the fingers open and the hand rises 1.5 cm while the cube is still seen;
    then the marker is lost to the end. The cube was carried up with the hand (its last
    second showed it carried down onto the stack) and ended 7 cm above the stack."""
    syn = synthesize("scenario1", seed=793000, noise="realistic", hand_rate_hz=15, hand_scale=1.3)
    assert np.nanmax(syn.recording.frame_t[:, 6]) < 10.6  # not seen after 10.6 s (of 11.1)
    assert _final_error(syn, 6) < 0.015


def test_a_cube_lost_under_the_pushing_hand_stays_on_the_table() -> None:
    """Harsh noise at 8 Hz, seed 689301 of the unseen-recordings bench: cube 4's marker is
    lost as the hand comes down to push it and seen again once, at the last frame, where
    the push left it. Following the hand with
    the hand-to-object offset measured as it came down took the cube 6 cm low, into the
    table, and up again with the rising hand: the push read as a pick up. It slides along
    the table, and the push is a push."""
    from handlfd.segmentation.api import segment_demonstration

    syn = synthesize("scenario4", seed=689301, noise="harsh", hand_rate_hz=8)
    stamps = syn.recording.frame_t[:, 4]
    assert not np.any((stamps > 11.3) & (stamps < 14.9))  # lost for the push (of 15 s)
    demo = process(syn.recording).demonstration
    k = demo.object_index(4)
    lost = (demo.t > 11.4) & (demo.t < 14.8)
    assert demo.p_ref_obj[lost, k, 2].min() > 0.04  # on the table (its marker 6 cm up), not in it
    labels = segment_demonstration(demo)
    assert [s.skill for s in labels.segments] == [s.skill for s in syn.labels.segments]


def test_a_cube_lost_before_the_hand_reaches_it_is_carried_not_moved_ahead() -> None:
    """Harsh noise at 15 Hz, seed 990200 of the unseen-recordings bench: cube 4's marker is
    lost 0.5 s after the hand sets off for it, 20 cm away, and seen again 4 s later on the
    stack. Two flipped orientations among its last observations took four good positions with
    them, the rest-to-moved test then put the cube on the stack at 1.2 s, before the hand
    was anywhere near, and its pick up and stack were not in its track (read as locates)."""
    from handlfd.segmentation.api import segment_demonstration

    syn = synthesize("scenario3", seed=990200, noise="harsh", hand_rate_hz=15)
    stamps = syn.recording.frame_t[:, 4]
    assert not np.any((stamps > 1.2) & (stamps < 5.1))  # lost from 1.2 s to 5.1 s
    demo = process(syn.recording).demonstration
    k, truth = _object_and_truth(demo, syn, 4)
    error = np.linalg.norm(demo.p_ref_obj[:, k] - truth, axis=1)
    assert np.nanmax(error[demo.t < 2.0]) < 0.015  # where it rests until the hand is there
    carry = (demo.t > 3.5) & (demo.t < 4.5)
    assert np.all(demo.obj_source[carry, k] == SOURCE_HAND)
    assert np.nanmax(error[demo.t < 5.5]) < 0.03
    labels = segment_demonstration(demo)
    assert [(s.skill, s.object) for s in labels.segments][:3] == [
        ("pick_up", 4),
        ("move_with", 4),
        ("stack", 4),
    ]


def test_a_cube_pushed_while_its_marker_is_lost_slides_on_the_table() -> None:
    """Harsh noise at 8 Hz, seed 789201 of the unseen-recordings bench: cube 7's marker is
    lost for 1.5 s of its push while the hand's estimated height strays 2.6 cm up. Followed
    with the hand (the hand-to-object offset kept, as for a held cube), the cube rose 3 cm
    off the table and the push read as two locates. The hand is beside the cube, not round
    it: it slides on the table."""
    from handlfd.segmentation.api import segment_demonstration

    syn = synthesize("scenario3", seed=789201, noise="harsh", hand_rate_hz=8)
    stamps = syn.recording.frame_t[:, 7]
    assert not np.any((stamps > 14.2) & (stamps < 15.5))  # lost mid-push
    demo = process(syn.recording).demonstration
    k = demo.object_index(7)
    lost = (demo.t > 14.2) & (demo.t < 15.5)
    assert np.all(demo.obj_source[(demo.t > 14.4) & (demo.t < 15.3), k] == SOURCE_HAND)
    assert np.all(np.abs(demo.p_ref_obj[lost, k, 2] - 0.06) < 0.012)  # marker 6 cm up
    labels = segment_demonstration(demo)
    assert ("push", 7) in [(s.skill, s.object) for s in labels.segments]


def test_a_cube_seen_once_before_a_long_gap_is_still_moved_by_the_hand() -> None:
    """Harsh noise at 15 Hz, seed 490200 of the unseen-recordings bench: cube 5's marker is
    lost at 0.73 s, while the hand is 25 cm away, and seen again 4 s later on the stack.
    The span the hand is near it holds one observation before the gap: too few to be
    "away" from where the cube is seen next (three in a row), so the cube had never left
    its rest there, was not filled from the hand, and read as already on the stack."""
    syn = synthesize("scenario3", seed=490200, noise="harsh", hand_rate_hz=15)
    stamps = syn.recording.frame_t[:, 5]
    assert not np.any((stamps > 0.75) & (stamps < 4.75))
    demo = process(syn.recording).demonstration
    k, truth = _object_and_truth(demo, syn, 5)
    error = np.linalg.norm(demo.p_ref_obj[:, k] - truth, axis=1)
    assert np.nanmax(error[demo.t < 2.0]) < 0.015  # at rest where it was
    assert np.all(demo.obj_source[(demo.t > 3.5) & (demo.t < 4.3), k] == SOURCE_HAND)
    assert np.nanmax(error[demo.t < 5.5]) < 0.04


@pytest.mark.parametrize("seed", [5, 6, 9])
def test_flipped_orientations_by_a_gap_keep_their_positions(seed: int) -> None:
    """Marker orientation noise as harsh (2.5 deg), a resting cube's marker lost for 2 s, and
    two of its last six poses before the gap flipped by 70 deg (a pose ambiguity: the centre
    is right). The positions stay observations up to the gap's edge; dropped with their
    orientations, the bisquare's run growth took their neighbours too (the last 0.1 s
    unobserved, and the fit there bent into the gap)."""
    from handlfd.geometry import matrix_from_quat, quat_from_matrix
    from handlfd.synth.noise import NoiseModel

    noise = NoiseModel(
        marker_sigma_m=0.002, marker_depth_sigma_m=0.006, marker_rot_sigma_deg=2.5
    ).without(
        "keypoint_noise",
        "deformation",
        "keypoint_nans",
        "marker_oscillation",
        "orientation_outliers",
        "marker_dropouts",
        "reference_dropouts",
        "timing_jitter",
    )
    syn = synthesize("scenario1", seed=seed, noise=noise, hand_rate_hz=30)
    rec = syn.recording
    marker = int(syn.labels.segments[4].object)  # the second cube picked: at rest until 10 s
    rec.frame_t[(rec.frame_t[:, marker] > 2.0) & (rec.frame_t[:, marker] < 4.0), marker] = np.nan
    last = np.flatnonzero(rec.frame_t[:, marker] <= 2.0)[-6:]
    c, s = np.cos(np.radians(70.0)), np.sin(np.radians(70.0))
    flip = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    for i in last[[1, 4]]:
        rec.frame_q[i, marker] = quat_from_matrix(matrix_from_quat(rec.frame_q[i, marker]) @ flip)
    demo = process(rec).demonstration
    k = demo.object_index(marker)
    t_last = rec.frame_t[last[-1], marker]
    assert demo.obj_observed[(demo.t > t_last - 0.1) & (demo.t <= t_last), k].all()
    rest = _interp(
        demo.t, syn.truth.t, syn.truth.p_ref_obj[:, list(syn.truth.object_ids).index(marker)]
    )
    assert (
        np.nanmax(np.linalg.norm(demo.p_ref_obj[demo.t < 9.0, k] - rest[demo.t < 9.0], axis=1))
        < 0.01
    )


@pytest.fixture(scope="module")
def harsh_288201():  # type: ignore[no-untyped-def]
    """Unseen-recordings bench seed 288201 (harsh noise at 4 Hz, scenario 3), processed."""
    syn = synth_cached("scenario3", 288201, "harsh", 4.0)
    return syn, process(syn.recording).demonstration


def test_a_cube_picked_and_stacked_unseen_is_carried_where_the_fingers_hold_it(
    harsh_288201,
) -> None:
    """Harsh noise at 4 Hz, seed 288201 of the unseen-recordings bench: cube 3's marker is
    lost from before the grasp until after the stack. The hand-to-cube offsets of the fill
    were read where the TCP passed nearest the marker (the top face), as it came down
    through it and rose through it again: about nothing, so the cube was carried 2-3 cm low,
    set down below the top of the cube it was stacked on, and the stack read as a place.
    Where the TCP is lowest at the cube, the fingers hold it."""
    from handlfd.segmentation.api import segment_demonstration

    syn, demo = harsh_288201
    stamps = syn.recording.frame_t[:, 3]
    assert not np.any((stamps > 1.7) & (stamps < 5.2))  # lost from 1.7 s to 5.2 s
    k, truth = _object_and_truth(demo, syn, 3)
    carry = (demo.t > 2.8) & (demo.t < 3.8)  # carried at 13 cm, then set down
    assert np.all(demo.obj_source[carry, k] == SOURCE_HAND)
    assert np.max(np.abs(demo.p_ref_obj[carry, k, 2] - truth[carry, 2])) < 0.015
    labels = segment_demonstration(demo)
    assert [s.skill for s in labels.segments] == [s.skill for s in syn.labels.segments]


def test_a_cube_pushed_unseen_does_not_follow_the_hand_back(harsh_288201) -> None:
    """The same recording: cube 6 is lost for the whole push (5.9 s to 9.6 s). Its fill
    followed the hand back 4 cm as the hand let go and drew away, then rested where the
    smoothed track bent into the gap, 2 cm short of where it is seen next: the push was
    planned 2 cm short. It is pushed along the line to where it is seen resting, never
    back, and rests there."""
    syn, demo = harsh_288201
    stamps = syn.recording.frame_t[:, 6]
    assert not np.any((stamps > 5.9) & (stamps < 9.6))
    k, truth = _object_and_truth(demo, syn, 6)
    lost = (demo.t > 5.9) & (demo.t < 9.6)
    xy = demo.p_ref_obj[lost, k, :2]
    along = (truth[-1, :2] - truth[0, :2]) / np.linalg.norm(truth[-1, :2] - truth[0, :2])
    assert np.all(np.diff(xy @ along) >= -1e-9)  # never back towards the hand
    rest = (demo.t > 8.5) & (demo.t < 9.6)  # pushed, the hand gone
    assert np.max(np.linalg.norm(demo.p_ref_obj[rest, k, :2] - truth[rest, :2], axis=1)) < 0.01


def test_a_cube_pushed_unseen_by_a_hand_that_came_down_away_from_it_is_pushed() -> None:
    """Harsh noise at 4 Hz, seed 3488301 of the unseen-recordings bench, scenario 4: cube 5
    is lost for its whole push (1.2 s to 4.2 s); the hand comes down 12 cm from it, glides to
    it and pushes it 5 cm. The gap was left missing (the hand was not beside the cube where
    it came down), the push read locate and the robot never pushed it (51 mm off). The cube
    is pushed from where the hand reaches it, at the hand's offset where it pushed it
    farthest."""
    from handlfd.segmentation.api import segment_demonstration

    syn = synth_cached("scenario4", 3488301, "harsh", 4.0)
    stamps = syn.recording.frame_t[:, 5]
    assert not np.any((stamps > 1.2) & (stamps < 4.2))
    demo = process(syn.recording).demonstration
    k, truth = _object_and_truth(demo, syn, 5)
    lost = (demo.t > 1.3) & (demo.t < 4.0)
    assert np.max(np.linalg.norm(demo.p_ref_obj[lost, k] - truth[lost], axis=1)) < 0.025
    labels = segment_demonstration(demo)
    assert [(s.skill, s.object) for s in labels] == [(s.skill, s.object) for s in syn.labels]


def test_a_hand_estimate_with_half_its_palm_deformed_is_bridged_not_fitted() -> None:
    """Harsh noise at 4 Hz, seed 1688300 of the unseen-recordings bench: at 8.78 s, as the
    hand holds cube 3, the index, ring and little MCP are estimated 6-8 cm off (the middle
    MCP 2 cm). Three of the six palm points fit a wrong pose within 2 cm: the smoothed
    hand rose 8 cm above the truth and moved 6 cm aside, the carry turned like a wave and
    was marked unknown. With no majority of its palm agreeing, the sample has no palm pose:
    the hand is bridged from the samples beside it."""
    from handlfd.segmentation.api import segment_demonstration

    syn = synth_cached("scenario4", 1688300, "harsh", 4.0)
    demo = process(syn.recording).demonstration
    grasp = (demo.t > 7.9) & (demo.t < 9.2)
    truth = np.stack(
        [np.interp(demo.t, syn.truth.t, syn.truth.p_ref_tcp[:, c]) for c in range(3)], axis=1
    )
    assert np.max(np.linalg.norm(demo.p_ref_tcp[grasp] - truth[grasp], axis=1)) < 0.03
    labels = segment_demonstration(demo)
    assert [s.skill for s in labels.segments] == [s.skill for s in syn.labels.segments]
    assert not any(s.unknown for s in labels.segments)
