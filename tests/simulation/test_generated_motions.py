"""Generated motions that are what runs, and a report that says so: a DMP or TP-GMM motion
that ends more than 1 cm from its step's goal is bent onto it, or (missing by more than
5 cm) replaced by the planner's; execution.json says which motion each step ran and how far
its end was; a step the robot did not reach is never reported a success."""

from __future__ import annotations

import os
from dataclasses import replace

import numpy as np
import pytest

from handlfd.geometry import rot_z, transform_from_Rp
from handlfd.simulation.paths import onto_goal
from handlfd.simulation.plan import GENERATED_MAX_FIX_M, GENERATED_TOL_M


def test_a_path_bent_onto_its_goal_keeps_its_start_and_ends_exactly_there() -> None:
    n = 40
    T = np.stack(
        [
            transform_from_Rp(rot_z(0.3 * s), np.array([0.4 * s, 0.1, 0.2]))
            for s in np.linspace(0, 1, n)
        ]
    )
    goal = transform_from_Rp(rot_z(0.5), np.array([0.43, 0.12, 0.18]))
    bent = onto_goal(T, goal)
    np.testing.assert_allclose(bent[0], T[0], atol=1e-12)
    np.testing.assert_allclose(bent[-1], goal, atol=1e-12)
    # The offset grows smoothly and monotonically along the path, never past the end's.
    shift = np.linalg.norm(bent[:, :3, 3] - T[:, :3, 3], axis=1)
    assert np.all(np.diff(shift) >= -1e-12) and shift.max() <= shift[-1] + 1e-12
    R = bent[:, :3, :3]
    np.testing.assert_allclose(R @ np.swapaxes(R, 1, 2), np.tile(np.eye(3), (n, 1, 1)), atol=1e-9)


mujoco = pytest.importorskip("mujoco", reason="simulation tests need the sim extra (MuJoCo)")
os.environ.setdefault("MUJOCO_GL", "egl")

from handlfd.simulation.executor import (  # noqa: E402
    _p2p,
    _placed,
    plan_program,
    simulate_program,
)
from handlfd.simulation.scene import SceneConfig, reach_margins  # noqa: E402
from handlfd.skills.program import Program, program_from_demonstration  # noqa: E402
from handlfd.synth import synthesize  # noqa: E402
from handlfd.workflow import process  # noqa: E402


def _program(sequence: str, seed: int) -> Program:
    syn = synthesize(sequence, seed=seed, noise="clean", hand_rate_hz=30)
    return program_from_demonstration(process(syn.recording).demonstration, syn.labels)


def _missing_by(offset_m: float, step: int):  # type: ignore[no-untyped-def]
    """A motion source whose motion for ``step`` ends ``offset_m`` beside its goal (as a TP-GMM
    trained on another demonstrator's grasps does), straight otherwise."""

    def source(i: int, start: np.ndarray, goal: np.ndarray):  # type: ignore[no-untyped-def]
        end = goal.copy()
        if i == step:
            end[:3, 3] += np.array([offset_m, 0.0, 0.0])
        return _p2p(start, end, 1.5)

    return source


@pytest.mark.parametrize("offset_m", [0.03, 0.115])
def test_a_generated_motion_that_misses_its_goal_is_bent_onto_it_or_replaced(offset_m) -> None:
    program = _program("pick_up@A,place", seed=61)
    place = next(i for i, s in enumerate(program.steps) if s.skill == "place")
    result = simulate_program(program, motions=_missing_by(offset_m, place), motion_name="tpgmm")
    assert result.success, (result.objects, result.steps)
    by_step = {st.step: st for st in result.steps}
    assert set(by_step) == set(range(1, len(program.steps) + 1))
    st = by_step[place + 1]
    assert st.generated_end_error_m == pytest.approx(offset_m, abs=1e-6)
    assert GENERATED_TOL_M < offset_m
    if offset_m <= GENERATED_MAX_FIX_M:
        assert st.motion == "tpgmm (corrected)" and st.motion_note is None, st
    else:
        assert st.motion == "planner", st
        assert st.motion_note == f"its end missed the goal by {1000 * offset_m:.1f} mm", st
    assert st.reached and st.end_error_m <= 0.01, st
    # The other travels ran as generated: they ended on their goals.
    for k, other in by_step.items():
        if k != place + 1 and other.motion is not None:
            err = other.generated_end_error_m
            assert other.motion == "tpgmm" and err is not None and err < 1e-6, other


def test_a_step_the_robot_did_not_reach_is_not_a_success() -> None:
    """A locate glide that goes on into the table (a bad program edit): the fingers stop on
    the table, every cube ends where the task wants it, and the run is still not a success."""
    program = _program("locate@A,pick_up@B,place", seed=62)
    k = next(i for i, s in enumerate(program.steps) if s.skill == "locate")
    step = program.steps[k]
    T_obj = program.objects[int(step.object)]  # type: ignore[arg-type]
    base = _placed(SceneConfig(), plan_program(program), program.objects).base_xyz[:2]  # type: ignore[index]
    glide = step.params.path_in_object
    end = T_obj @ glide[-1]
    # Away from every cube, inside the arm's reach: the direction whose end is clearest.
    cubes = np.array([T[:2, 3] for T in program.objects.values()])
    best = None
    for ang in np.radians(np.arange(0, 360, 15)):
        d = np.array([np.cos(ang), np.sin(ang), 0.0])
        tip = end.copy()
        tip[:3, 3] = end[:3, 3] + 0.2 * d
        tip[2, 3] = -0.03  # 3 cm into the table
        if reach_margins(tip[None, :3, 3], tip[None, :3, :3], base)[0] < 0.05:
            continue
        clear = float(np.min(np.linalg.norm(cubes - tip[:2, 3], axis=1)))
        if best is None or clear > best[0]:
            best = (clear, tip)
    assert best is not None and best[0] > 0.12, best
    tail = np.stack([end + s * (best[1] - end) for s in np.linspace(0.1, 1.0, 20)])
    tail[:, :3, :3] = end[:3, :3]
    program.steps[k] = replace(
        step,
        params=replace(
            step.params, path_in_object=np.concatenate([glide, np.linalg.inv(T_obj) @ tail])
        ),
    )

    result = simulate_program(program, clearance_m=None)
    assert max(o["error_m"] for o in result.objects.values()) < 0.02, result.objects
    st = next(s for s in result.steps if s.step == k + 1)
    assert not st.reached and st.end_error_m > 0.01, st
    assert not result.success


def test_a_generated_rise_leaves_its_start_upwards() -> None:
    from handlfd.simulation.paths import RISE_FIRST_M, up_first

    n = 60
    s = np.linspace(0.0, 1.0, n)
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, 0, 3] = 0.3 - 0.035 * np.clip(3 * s, 0, 1)  # slides 3.5 cm across first ...
    T[:, 2, 3] = 0.04 - 0.018 * np.sin(np.pi * np.clip(3 * s, 0, 1)) + 0.15 * s**2  # ... dipping
    out = up_first(T)
    assert np.all(out[:, 2, 3] >= T[0, 2, 3] - 1e-12)  # never below where it starts
    low = out[:, 2, 3] < T[0, 2, 3] + 1e-3
    assert np.allclose(out[low, :2, 3], T[0, :2, 3])  # no motion across while still down
    high = out[:, 2, 3] >= T[0, 2, 3] + RISE_FIRST_M
    assert np.allclose(out[high, :2, 3], T[high, :2, 3])  # as generated once clear
    assert np.allclose(out[[0, -1]], T[[0, -1]])


def test_a_dmp_of_a_lift_off_that_dips_does_not_drag_the_cube() -> None:
    """bench_relocation seed 30302 (8 Hz ... 30 Hz cycle, here 30 Hz): the DMP of the rise
    with cube 3 first dips 1.8 cm and slides 3.5 cm; the cube was dragged along the table
    and placed 2.2 cm off (six relocations failed so)."""
    from handlfd.generalization.dmp import attach_motions, dmp_motions
    from handlfd.segmentation.api import segment_demonstration

    syn = synthesize("scenario4", seed=30302, hand_rate_hz=30.0)
    demo = process(syn.recording).demonstration
    labels = segment_demonstration(demo, t_end=float(syn.recording.hand_t[-1]))
    program = program_from_demonstration(demo, labels)
    attach_motions(program, demo, labels)
    moved = program.relocated({7: (-0.059, -0.023, 3.0)})
    result = simulate_program(moved, motions=dmp_motions(moved), motion_name="dmp")
    assert result.objects["3"]["error_m"] < 0.01 and result.success, result.objects
