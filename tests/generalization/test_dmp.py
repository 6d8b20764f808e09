"""Cartesian DMPs: reproduce a demonstrated segment, reach a moved goal."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("movement_primitives", reason="DMPs need the sim extra (movement-primitives)")

from handlfd.generalization.dmp import DMP_DT, learn_segment_dmps, plot_dmps
from handlfd.geometry import transform_from_pq
from handlfd.workflow import process
from tests.conftest import synth_cached

REPRO_TOL_M = 0.005


def _interp(t_new, t, x):
    return np.stack([np.interp(t_new, t, x[:, c]) for c in range(x.shape[1])], axis=1)


def test_dmp_reproduces_segments_that_start_at_rest_and_reaches_a_moved_goal(tmp_path) -> None:
    syn = synth_cached("scenario1", 71, "realistic", 15.0)
    demo = process(syn.recording).demonstration
    dmps = learn_segment_dmps(demo, syn.labels)
    assert [d.skill for d in dmps] == list(syn.labels.skills)
    checked = 0
    items = []
    for seg_dmp in dmps:
        T, p, q = seg_dmp.generate()
        items.append((seg_dmp, (T, p, q)))
        start_speed = np.linalg.norm(np.gradient(seg_dmp.p, seg_dmp.t, axis=0)[0])
        if start_speed < 0.03:  # a DMP starts from rest
            err = np.linalg.norm(_interp(seg_dmp.t, T, p) - seg_dmp.p, axis=1)
            assert err.max() < REPRO_TOL_M, (seg_dmp.skill, err.max())
            checked += 1
        goal = transform_from_pq(seg_dmp.p[-1] + np.array([0.06, -0.04, 0.0]), seg_dmp.q[-1])
        T2, p2, _ = seg_dmp.generate(goal=goal)
        assert np.linalg.norm(p2[-1] - goal[:3, 3]) < REPRO_TOL_M, seg_dmp.skill
    assert checked >= 3
    plot_dmps(items, tmp_path / "dmp.png")
    assert (tmp_path / "dmp.png").stat().st_size > 10_000


def test_relocated_dmp_goals_follow_the_objects() -> None:
    from handlfd.generalization.relocation import adapt_with_dmps
    from handlfd.geometry import invert_transform
    from handlfd.skills.program import program_from_demonstration

    syn = synth_cached("scenario3", 72, "realistic", 15.0)
    demo = process(syn.recording).demonstration
    program = program_from_demonstration(demo, syn.labels)
    first = program.steps[0]  # pick_up
    moved = program.relocated({first.object: (0.05, -0.03, 25.0)})
    result = adapt_with_dmps(demo, syn.labels, program, moved)
    assert all(r.goal_error_m < REPRO_TOL_M for r in result)
    # The new grasp is the old one in the moved object's frame (eq. 3.7).
    dmp0 = result[0].dmp
    T_end = transform_from_pq(dmp0.p[-1], dmp0.q[-1])
    rel_before = invert_transform(program.objects[first.object]) @ T_end
    rel_after = invert_transform(moved.objects[first.object]) @ result[0].goal
    np.testing.assert_allclose(rel_after, rel_before, atol=1e-9)


def test_the_tabulated_forcing_term_changes_nothing_but_the_speed() -> None:
    syn = synth_cached("scenario1", 71, "realistic", 15.0)
    seg_dmp = learn_segment_dmps(process(syn.recording).demonstration, syn.labels)[2]
    goal = transform_from_pq(seg_dmp.p[-1] + np.array([0.03, 0.02, 0.0]), seg_dmp.q[-1])
    T, p, q = seg_dmp.generate(goal=goal)
    seg_dmp.dmp.configure(start_y=seg_dmp.dmp.start_y, goal_y=seg_dmp.dmp.goal_y)
    duration = seg_dmp.dmp.execution_time_
    assert duration / DMP_DT == pytest.approx(round(duration / DMP_DT), abs=1e-9)
    T0, Y0 = seg_dmp.dmp.open_loop(
        run_t=duration - 1e-6 * DMP_DT,
        step_function="euler-cython",
        quaternion_step_function="cython",
    )
    assert T0[-1] == pytest.approx(duration, abs=1e-9)
    np.testing.assert_allclose(T, T0)
    np.testing.assert_allclose(p, Y0[:, :3], atol=1e-12)
    q0 = Y0[:, [4, 5, 6, 3]]
    np.testing.assert_allclose(q, q0 / np.linalg.norm(q0, axis=1, keepdims=True), atol=1e-12)


def test_a_dmp_stored_in_a_program_step_generates_the_same_motion() -> None:
    import json

    from handlfd.errors import HandlfdError
    from handlfd.generalization.dmp import dmp_from_motion, motion_json

    syn = synth_cached("scenario2", 72, "realistic", 30.0)
    demo = process(syn.recording).demonstration
    for seg in learn_segment_dmps(demo, syn.labels)[:3]:
        motion = json.loads(json.dumps(motion_json(seg)))  # through JSON text
        again = dmp_from_motion(seg.skill, seg.object, motion)
        goal = transform_from_pq(seg.p[-1] + np.array([0.05, 0.03, 0.0]), seg.q[-1])
        start = transform_from_pq(seg.p[0] + np.array([-0.02, 0.0, 0.01]), seg.q[0])
        _, p0, q0 = seg.generate(start=start, goal=goal)
        _, p1, q1 = again.generate(start=start, goal=goal)
        assert np.abs(p1 - p0).max() < 1e-4, seg.skill  # weights kept to 4 decimals
        assert np.abs(np.abs(np.sum(q0 * q1, axis=1)) - 1).max() < 1e-6
        _, p2, _ = again.generate()  # without a new start/goal: the demonstrated ones
        assert np.linalg.norm(p2[-1] - seg.p[-1]) < REPRO_TOL_M
    bad = dict(motion_json(seg), weights=[1.0, 2.0])
    with pytest.raises(HandlfdError, match=r"step 4: bad 'motion'.*weights"):
        dmp_from_motion("place", 3, bad, "step 4")
    with pytest.raises(HandlfdError, match="kind"):
        dmp_from_motion("place", 3, dict(motion_json(seg), kind="spline"))


def test_a_short_segment_cut_by_the_segmenter_is_learned_without_blowing_up() -> None:
    """Scenario 2, seed 9802 at 30 Hz: the HMM cuts a 0.63 s move_with (20 samples); fitted
    without a ridge its weights reach 1e6 and the DMP runs 4.2 m away."""
    from handlfd.segmentation.api import segment_demonstration
    from handlfd.synth import synthesize

    syn = synthesize("scenario2", seed=9802, hand_rate_hz=30.0)
    demo = process(syn.recording).demonstration
    labels = segment_demonstration(demo)
    dmps = learn_segment_dmps(demo, labels)
    short = min(dmps, key=lambda d: d.t[-1])
    assert short.t[-1] < 0.8
    for seg_dmp in dmps:
        T, p, _ = seg_dmp.generate()
        err = np.linalg.norm(_interp(seg_dmp.t, T, p) - seg_dmp.p, axis=1)
        assert err.max() < 0.05, (seg_dmp.skill, seg_dmp.t[-1], err.max())
