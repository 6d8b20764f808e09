"""Closed-loop execution: the executor watches the simulated cubes, as a cell would with its
camera, and corrects a push that left its cube off target and a grasp that does not hold."""

from __future__ import annotations

import os

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")
pytest.importorskip("mujoco", reason="simulation tests need the sim extra (MuJoCo)")

from handlfd.simulation import corrections
from handlfd.simulation.events import (
    CorrectionBlocked,
    CorrectivePlace,
    CorrectivePush,
    GraspRetry,
    PushReplanned,
    PushResult,
)
from handlfd.simulation.executor import PUSH_TOL_M, execute, plan_program
from handlfd.skills.program import Program, program_from_demonstration
from handlfd.synth import synthesize
from handlfd.workflow import process


def _program(sequence: str, seed: int) -> Program:
    syn = synthesize(sequence, seed=seed, noise="clean", hand_rate_hz=30)
    return program_from_demonstration(process(syn.recording).demonstration, syn.labels)


def _run_misplanned(program: Program, marker: int, offset: tuple[float, float]):  # type: ignore[no-untyped-def]
    """Plan as if cube ``marker`` stood ``offset`` [m] from where it really stands."""
    believed = program.relocated({marker: (*offset, 0.0)})
    phases = plan_program(believed)
    expected = {k: T[:3, 3] for k, T in program.final_poses().items()}
    return execute(program.objects, phases, mode="test", expected=expected)


def test_a_cube_not_where_the_plan_left_it_is_pushed_from_where_it_is() -> None:
    """The plan thinks the cube 2.5 cm beside where it is (as a push before it, or one of
    a neighbour, may leave it): the push is planned again from where it is seen."""
    program = _program("push@A", seed=41)
    cube = int(program.steps[0].object)  # type: ignore[arg-type]
    believed_final = program.relocated({cube: (0.0, 0.025, 0.0)}).final_poses()[cube]
    result = _run_misplanned(program, cube, (0.0, 0.025))
    (replanned,) = [e for e in result.events if isinstance(e, PushReplanned)]
    assert replanned.object == cube and abs(replanned.moved_m - 0.025) < 0.002
    final = [e for e in result.events if isinstance(e, PushResult)]
    assert final[-1].error_m <= PUSH_TOL_M
    got = np.array(result.objects[str(cube)]["final_position"])
    assert np.linalg.norm(got[:2] - believed_final[:2, 3]) <= PUSH_TOL_M + 0.002


@pytest.mark.parametrize("offset", [(0.0, 0.035), (0.03, 0.0)])
def test_a_push_planned_again_ends_its_step_where_the_plan_goes_on(offset) -> None:
    """The cube found 3-3.5 cm from where the plan has it (a grasp beside it knocked it:
    bench_relocation --seed 40000, scenario 4): the push planned again from where it is
    takes it to its goal from another side and ends 2-3 cm from where the planned push
    ends; back on the plan, the step is done. It read "not reached" and the run failed
    with every cube within 4 mm."""
    program = _program("push@A", seed=41)
    cube = int(program.steps[0].object)  # type: ignore[arg-type]
    believed = program.relocated({cube: (*offset, 0.0)})
    expected = {k: T[:3, 3] for k, T in believed.final_poses().items()}
    result = execute(program.objects, plan_program(believed), mode="test", expected=expected)
    assert [e for e in result.events if isinstance(e, PushReplanned)]
    assert all(st.reached for st in result.steps), result.steps
    assert result.success


def test_a_push_that_misses_its_target_is_pushed_again(monkeypatch) -> None:
    program = _program("push@A", seed=41)
    cube = int(program.steps[0].object)  # type: ignore[arg-type]
    # The plan thinks the cube 2.5 cm beside where it is, and its push is not planned again
    # from where the cube is seen: it ends off target.
    monkeypatch.setattr(corrections, "REPLAN_PUSH_M", np.inf)
    monkeypatch.setattr(corrections, "REPLAN_PUSH_DEG", np.inf)
    believed_final = program.relocated({cube: (0.0, 0.025, 0.0)}).final_poses()[cube]
    result = _run_misplanned(program, cube, (0.0, 0.025))
    pushes = [e for e in result.events if isinstance(e, CorrectivePush)]
    final = [e for e in result.events if isinstance(e, PushResult)]
    assert pushes and pushes[0].error_m > PUSH_TOL_M
    assert final[-1].error_m <= PUSH_TOL_M and final[-1].corrections == len(pushes)
    # The corrections' path is counted apart (the task's own path is the thesis's measure).
    assert 0.05 < result.correction_path_m < result.path_length_m
    # Where the plan wanted it (what the corrections aim at), within 1 cm.
    got = np.array(result.objects[str(cube)]["final_position"])
    assert np.linalg.norm(got[:2] - believed_final[:2, 3]) <= PUSH_TOL_M + 0.002


def test_a_grasp_that_does_not_hold_is_made_again_where_the_cube_is() -> None:
    program = _program("pick_up@A,place", seed=42)
    cube = int(program.steps[0].object)  # type: ignore[arg-type]
    result = _run_misplanned(program, cube, (0.035, 0.0))  # the fingers come down beside it
    retries = [e for e in result.events if isinstance(e, GraspRetry)]
    assert retries and any(w in retries[0].reason for w in ("off the fingers", "nothing"))
    assert result.objects[str(cube)]["error_m"] < 0.02, result.objects
    assert result.success


def test_after_a_correction_the_robot_goes_on_without_swinging_its_wrist() -> None:
    """Unseen-recordings bench, clean noise at 8 Hz, seed 81301: a corrective push, then back
    to the plan. The IK once started that way on the other gripper branch: the wrist swung
    half a turn and flung the cube 56 cm. The robot's joints move smoothly throughout."""
    from handlfd.segmentation.api import segment_demonstration
    from handlfd.simulation.executor import CONTROL_DT
    from handlfd.workflow import simulate

    syn = synthesize("scenario4", seed=81301, noise="clean", hand_rate_hz=8)
    demo = process(syn.recording).demonstration
    labels = segment_demonstration(demo)
    result = simulate(demo, labels)
    assert any(isinstance(e, CorrectivePush) for e in result.events)
    assert result.success, result.objects
    q = result.joint_trajectory[:, 1:8]
    # Commands at 100 Hz within the iiwa's joint speeds (135 deg/s at most), jumps excluded.
    speed = np.abs(np.diff(q, axis=0)) / CONTROL_DT
    assert speed.max() < np.radians(140.0), np.degrees(speed.max())


@pytest.mark.parametrize("turn_deg", [35.0, 45.0])
def test_a_cube_turned_to_its_push_is_met_where_its_footprint_reaches(turn_deg: float) -> None:
    """Harsh bench seed 191300: a cube turned 45 degrees to its push, pushed as if square to
    it, went on 1 cm past its goal, and back 1 cm past it on each of the two corrections
    (ending 10.3 mm off). Here: the same push, the cube turned on its spot."""
    from dataclasses import replace as dc_replace

    from handlfd.geometry import rot_z

    program = _program("push@A", seed=43)
    cube = int(program.steps[0].object)  # type: ignore[arg-type]
    turn = np.radians(turn_deg)
    objects = dict(program.objects)
    objects[cube] = objects[cube].copy()
    objects[cube][:3, :3] = objects[cube][:3, :3] @ rot_z(turn)[:3, :3]
    step = program.steps[0]
    d = step.params.displacement_in_object
    c, s = np.cos(-turn), np.sin(-turn)
    params = dc_replace(
        step.params, displacement_in_object=np.array([c * d[0] - s * d[1], s * d[0] + c * d[1]])
    )
    turned = dc_replace(
        program, objects=objects, steps=[dc_replace(step, params=params), *program.steps[1:]]
    )
    # The same displacement in the world; the cube meets the fingers turned.
    assert np.allclose(
        turned.final_poses()[cube][:2, 3], program.final_poses()[cube][:2, 3], atol=1e-6
    )
    expected = {k: T[:3, 3] for k, T in turned.final_poses().items()}
    result = execute(turned.objects, plan_program(turned), mode="test", expected=expected)
    final = [e for e in result.events if isinstance(e, PushResult)][-1]
    assert final.error_m <= PUSH_TOL_M and final.corrections <= 1, result.events


def test_a_push_again_beside_a_stack_turns_the_palm_clear_of_it() -> None:
    """Flickering markers, seed 297200: the push of cube 6 ends 12.8 mm off, towards the
    stack of cube 5 on cube 1; pushed again from that side with the palm across the push,
    the palm knocked cube 5 off the stack (16 cm off); then the push again was left out and
    the cube set down on its target instead. With the palm turned where it clears the stack
    (PALM_TURNS), the push again is made, and the stack stays."""
    from dataclasses import replace

    from handlfd.segmentation.api import segment_demonstration
    from handlfd.synth import noise_preset
    from handlfd.workflow import simulate

    noise = replace(
        noise_preset("realistic"),
        dropout_rate_near_hand_hz=3.0,
        dropout_mean_s=0.12,
        dropout_max_s=0.4,
    )
    syn = synthesize("scenario3", seed=297200, noise=noise, hand_rate_hz=15)
    demo = process(syn.recording).demonstration
    labels = segment_demonstration(demo)
    result = simulate(demo, labels)
    assert not [e for e in result.events if isinstance(e, CorrectionBlocked)], result.events
    pushed = [e for e in result.events if isinstance(e, CorrectivePush)]
    assert [e.object for e in pushed] == [6], result.events
    final = [e for e in result.events if isinstance(e, PushResult) and e.object == 6][-1]
    assert final.error_m <= PUSH_TOL_M and final.corrections == 1
    assert result.objects["5"]["error_m"] < 0.01 and result.success


def test_a_set_down_just_out_of_reach_is_made_where_it_is_in_reach(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """Unseen-recordings bench, the camera high and far (1.4 m, 80 deg), seed 494300: the
    push of cube 3 leaves it 10.8 mm off sideways; pushing it again would touch cube 6 beside
    it, and setting it down on its target needs the fingers 0.1 mm beyond the arm's reach.
    It is set down where the reach ends, under a millimetre from the target, not left 1 cm
    off."""
    from handlfd.segmentation.api import segment_demonstration
    from handlfd.simulation.events import CorrectionBlocked
    from handlfd.workflow import simulate

    syn = synthesize(
        "scenario4",
        seed=494300,
        noise="realistic",
        hand_rate_hz=15,
        camera_distance_m=1.4,
        camera_elevation_deg=80.0,
    )
    demo = process(syn.recording).demonstration
    moved = []
    goal_in_reach = corrections._goal_in_reach

    def spy(run, ph, heading):  # type: ignore[no-untyped-def]
        near = goal_in_reach(run, ph, heading)
        if near is not None:
            moved.append(float(np.linalg.norm(near[:3, 3] - ph.goal[:3, 3])))
        return near

    monkeypatch.setattr(corrections, "_goal_in_reach", spy)
    result = simulate(demo, segment_demonstration(demo))
    kinds = [type(e) for e in result.events if getattr(e, "object", None) == 3]
    assert CorrectionBlocked in kinds, kinds
    assert kinds[kinds.index(CorrectionBlocked) + 1] is CorrectivePlace, kinds
    assert moved and 0.0 < moved[0] <= corrections.PLACE_PULL_MAX_M, moved
    final = [e for e in result.events if isinstance(e, PushResult) and e.object == 3][-1]
    assert final.error_m <= corrections.PLACE_PULL_MAX_M, final
    assert result.objects["3"]["error_m"] < 0.005 and result.success, result.objects


def test_a_push_again_out_of_reach_is_made_a_pick_and_place(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """Unseen-recordings bench, clean noise at 4 Hz, seed 780101: the push of cube 1 goes
    12 mm past its target; pushing it back upright is out of the arm's reach. Where no
    leaned push reaches either (here: none tried; leaned 10 degrees it does, next test),
    the cube is picked up and set down on its target (said after why the push is not
    made), and the console says so."""
    from handlfd.cli.common import _event_line
    from handlfd.segmentation.api import segment_demonstration
    from handlfd.simulation import reach
    from handlfd.simulation.events import CorrectionOutOfReach
    from handlfd.workflow import simulate

    monkeypatch.setattr(reach, "PUSH_LEANS_DEG", ())
    syn = synthesize("scenario2", seed=780101, noise="clean", hand_rate_hz=4)
    demo = process(syn.recording).demonstration
    result = simulate(demo, segment_demonstration(demo))
    kinds = [type(e) for e in result.events if getattr(e, "object", None) == 1]
    far = kinds.index(CorrectionOutOfReach)
    assert kinds[far + 1] is CorrectivePlace, kinds
    (placed,) = [e for e in result.events if isinstance(e, CorrectivePlace)]
    assert placed.error_m > 0.01
    final = [e for e in result.events if isinstance(e, PushResult)][-1]
    assert final.object == 1 and final.error_m <= PUSH_TOL_M and final.corrections == 1
    assert result.objects["1"]["error_m"] < 0.01 and result.success, result.objects
    assert "picked up and set down" in str(_event_line(placed))


@pytest.mark.parametrize(("seed", "noise"), [(2384100, "realistic"), (780101, "clean")])
def test_a_push_again_inside_the_arms_inner_reach_leans_the_fingers_towards_the_base(
    seed: int, noise: str
) -> None:
    """Unseen-recordings bench at 4 Hz, scenario 2, seed 2384100 (realistic noise): the
    push leaves cube 4 12 mm aside from a target 29 mm inside the arm's inner reach (the
    wrist above the TCP 0.41 m from joint 2, nearer than 0.44 m); pushing it again upright,
    and picking and placing it, were out of reach, and it stayed 11.6 mm off. Leaned 5
    degrees towards the base, the wrist 24 mm farther out, the fingers push it onto its
    target, and the console says how. (Seed 780101, clean: the push back of cube 1, which
    was made a pick and place; leaned 10 degrees.)"""
    from handlfd.cli.common import _event_line
    from handlfd.simulation.events import CorrectionOutOfReach
    from handlfd.simulation.paths import PUSH_LEANS_DEG
    from handlfd.workflow import simulate, teach

    syn = synthesize("scenario2", seed=seed, noise=noise, hand_rate_hz=4)  # type: ignore[arg-type]
    result = simulate(teach(syn.recording, with_program=False))
    assert not [e for e in result.events if isinstance(e, CorrectionOutOfReach)]
    again = next(e for e in result.events if isinstance(e, CorrectivePush))
    assert again.error_m > 0.01 and again.leaned_deg in PUSH_LEANS_DEG, again
    final = [e for e in result.events if isinstance(e, PushResult)][-1]
    assert final.object == again.object and final.error_m <= PUSH_TOL_M, final
    assert result.objects[str(again.object)]["error_m"] < 0.005 and result.success
    assert f"leaned {again.leaned_deg:.0f} deg towards the robot base" in str(_event_line(again))


def test_the_palm_keeps_clear_of_a_stacked_cube_turned_against_it() -> None:
    """A cube's footprint is turned as its marker is: turned against the palm, its corner
    reaches up to half its diagonal towards it. Square to the palm the gap is the same
    either way; turned 45 degrees the corner comes 12 mm nearer."""
    from handlfd.geometry import rot_z, rotation_from_zy, transform_from_Rp
    from handlfd.simulation.paths import PALM_HALF_M, push_blocked
    from handlfd.simulation.scene import CUBE_HALF_M

    R = rotation_from_zy(np.array([0.0, 0.0, -1.0]), np.array([0.0, 1.0, 0.0]))
    beside = PALM_HALF_M[0] + CUBE_HALF_M + 0.006  # 6 mm clear across the palm
    for yaw, gap in (
        (0.0, 0.006),
        (np.pi / 2, 0.006),
        (np.pi / 4, 0.006 - 0.03 * (np.sqrt(2) - 1)),
    ):
        cube = transform_from_Rp(rot_z(yaw), np.array([0.3 + beside, 0.0, 0.12]))
        palm = R[:2, :2].T @ np.array([1.0, 0.0])
        assert abs(palm[0]) == pytest.approx(1.0)  # the palm's narrow side faces the cube
        pose = transform_from_Rp(R, np.array([0.3, 0.0, 0.035]))
        path = np.stack([transform_from_Rp(R, np.array([0.3, -0.05, 0.035])), pose])
        found = push_blocked(path, {2: cube})
        if gap >= 0.004:
            assert found is None, (yaw, found)
        else:
            assert found is not None and found[0] == 2 and found[1] == pytest.approx(gap, abs=1e-9)


def test_a_push_beside_a_stack_turns_the_palm_to_where_it_clears_it() -> None:
    """Unseen-recordings bench, realistic noise at 15 Hz, seed 2086101: cube 6 is pushed
    5.5 cm past the stack of cube 2 on cube 5. Across the push the palm clips the stack
    (30 mm into it), along it too (8 mm): turned along, the palm knocked cube 2 off. Turned
    45 degrees (the fingers' edge on the push's line) it is 5 mm clear; with the short
    run-up too, the palm comes down farther from the stack and clears it by 15 mm or more."""
    from handlfd.geometry import rot_z, transform_from_Rp
    from handlfd.simulation.paths import (
        PALM_CLEARANCE_M,
        PALM_TURNS,
        PUSH_SHORT_RUN_UP_M,
        _fingers_ahead_m,
        _palm_gap,
        behind_contact_m,
        push_blocked,
        push_path,
    )
    from handlfd.simulation.plan import Phase

    def cube(x: float, y: float, z: float, yaw_deg: float) -> np.ndarray:
        return transform_from_Rp(rot_z(np.radians(yaw_deg)), np.array([x, y, z]))

    poses = {
        2: cube(0.212, -0.1307, 0.1195, 51.2),
        5: cube(0.2121, -0.1289, 0.0595, -24.5),
        6: cube(0.3411, -0.1996, 0.0594, 24.2),
    }
    goal = cube(0.3957, -0.2017, 0.0594, 35.0)
    above = transform_from_Rp(np.diag([1.0, -1.0, -1.0]), np.array([0.212, -0.131, 0.19]))
    tt, T = push_path(above, poses[6], goal, poses, 6)  # type: ignore[misc]
    others = {k: v for k, v in poses.items() if k != 6}
    assert push_blocked(T, others) is None
    low = T[:, 2, 3] <= T[:, 2, 3].min() + 1e-6
    gaps = [_palm_gap(Tk[:3, :3], Tk[:2, 3], poses[2]) for Tk in T[low]]
    assert min(gaps) >= PALM_CLEARANCE_M, min(gaps)
    assert np.linalg.norm(T[low][0, :2, 3] - poses[6][:2, 3]) < 0.08  # the short run-up
    # Turned 45 degrees: the fingers reach 5 mm farther ahead, and the push ends as far
    # behind the goal as much sooner.
    turn = PALM_TURNS[2]
    assert _fingers_ahead_m(turn) == pytest.approx(0.012 * (np.sqrt(2) - 1))
    d = (goal[:2, 3] - poses[6][:2, 3]) / np.linalg.norm(goal[:2, 3] - poses[6][:2, 3])
    across = np.cross([0.0, 0.0, 1.0], np.append(d, 0.0))[:2]
    assert abs(T[low][0, :2, 1] @ across) == pytest.approx(np.cos(turn), abs=1e-9)
    # Where the turned fingers come down is measured from where they meet the cube: 4 mm
    # behind it (9 mm, with the turn left out), so the base must reach it as planned.
    behind = behind_contact_m(T, poses[6], goal)
    assert behind[low][0] == pytest.approx(PUSH_SHORT_RUN_UP_M, abs=1e-6)
    push = Phase("push", tt, T, 0.0, object=6, goal=goal, found=poses)
    assert push.required()[np.flatnonzero(low)[0]]


def test_a_corrective_push_beside_a_turned_stacked_cube_leaves_the_stack_standing() -> None:
    """Unseen-recordings bench, harsh noise at 4 Hz, seed 1388101: the push of cube 1 ends
    7.7 mm off, the stack of cube 2 (turned 112 degrees) on cube 4 beside it. The corrective
    push, planned with the stacked cube's footprint square to the palm (7 mm clear), went
    down 0.2 mm from it and the palm knocked it off the stack (76 mm off)."""
    from handlfd.segmentation.api import segment_demonstration
    from handlfd.workflow import simulate

    syn = synthesize("scenario2", seed=1388101, noise="harsh", hand_rate_hz=4)
    demo = process(syn.recording).demonstration
    result = simulate(demo, segment_demonstration(demo))
    final = [e for e in result.events if isinstance(e, PushResult) and e.object == 1][-1]
    assert final.error_m <= PUSH_TOL_M and final.corrections >= 1, result.events
    assert result.objects["2"]["error_m"] < 0.01 and result.objects["4"]["error_m"] < 0.01
    assert result.success, result.objects


def test_a_push_past_a_stack_leaves_it_standing() -> None:
    """The recording of seed 2086101 (realistic noise at 15 Hz), segmented and reproduced:
    the palm pushing cube 6 past the stack knocked cube 2 off it (95 mm off)."""
    from handlfd.segmentation.api import segment_demonstration
    from handlfd.workflow import simulate

    syn = synthesize("scenario2", seed=2086101, noise="realistic", hand_rate_hz=15)
    demo = process(syn.recording).demonstration
    result = simulate(demo, segment_demonstration(demo))
    assert result.objects["2"]["error_m"] < 0.01, result.objects
    assert result.success, result.objects
