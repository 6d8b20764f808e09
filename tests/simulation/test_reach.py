"""Reachability that degrades: a pose out of the arm's reach is pulled into it (a locate
glide that goes on past its object is shortened first) and the run goes on; only a grasp,
set-down or push the arm cannot reach stops the task, with a sentence naming the step."""

from __future__ import annotations

import os
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from handlfd.errors import HandlfdError
from handlfd.geometry import rotation_from_zy, transform_from_Rp
from handlfd.simulation.events import ClampedToReach
from handlfd.simulation.scene import (
    REACH_PULL_MARGIN_M,
    SceneConfig,
    auto_base,
    pulled_into_reach,
    reach_margins,
)

DOWN = np.diag([1.0, -1.0, -1.0])  # TCP approach axis straight down


def _poses(*xyz: tuple[float, float, float]) -> np.ndarray:
    return np.stack([transform_from_Rp(DOWN, np.array(p)) for p in xyz])


def test_poses_out_of_reach_are_pulled_in_and_only_those() -> None:
    base = (0.0, 0.0)
    T = _poses((0.6, 0.1, 0.2), (1.25, 0.3, 0.15), (0.08, -0.05, 0.35))
    before = reach_margins(T[:, :3, 3], T[:, :3, :3], base)
    assert before[0] > 0 and before[1] < 0 and before[2] < 0  # in, too far, too close
    pulled = pulled_into_reach(T, base)
    after = reach_margins(pulled[:, :3, 3], pulled[:, :3, :3], base)
    np.testing.assert_array_equal(pulled[0], T[0])
    np.testing.assert_allclose(after[1:], REACH_PULL_MARGIN_M, atol=1e-9)
    # Moved sideways only: height and orientation kept, along the line to the base.
    np.testing.assert_allclose(pulled[:, 2, 3], T[:, 2, 3])
    np.testing.assert_allclose(pulled[:, :3, :3], T[:, :3, :3])
    for k in (1, 2):
        a, b = T[k, :2, 3], pulled[k, :2, 3]
        assert abs(a[0] * b[1] - a[1] * b[0]) < 1e-9  # same bearing from the base
    assert np.linalg.norm(pulled[1, :2, 3]) < np.linalg.norm(T[1, :2, 3])
    assert np.linalg.norm(pulled[2, :2, 3]) > np.linalg.norm(T[2, :2, 3])


def test_the_base_reaches_every_required_pose_when_none_reaches_everything() -> None:
    near = [(0.05 * i, 0.03 * i, 0.1) for i in range(5)]
    far = [(2.0, 2.0, 0.15)]  # a travel no base can reach together with the rest
    T = _poses(*near, *far)
    objects = np.array([[0.0, 0.0], [0.2, 0.12]])
    with pytest.raises(HandlfdError, match="no robot base position reaches"):
        auto_base(T[:, :3, 3], T[:, :3, :3], objects)
    required = np.array([True] * len(near) + [False])
    x, y, _ = auto_base(T[:, :3, 3], T[:, :3, :3], objects, required)
    margins = reach_margins(T[:, :3, 3], T[:, :3, :3], (x, y))
    assert np.all(margins[required] >= 0), margins
    # When one base reaches everything, which poses are required changes nothing.
    T2 = T[: len(near)]
    assert auto_base(T2[:, :3, 3], T2[:, :3, :3], objects) == auto_base(
        T2[:, :3, 3], T2[:, :3, :3], objects, required[: len(near)]
    )


# -- on the simulated arm ----------------------------------------------------------------

mujoco = pytest.importorskip("mujoco", reason="simulation tests need the sim extra (MuJoCo)")
os.environ.setdefault("MUJOCO_GL", "egl")

from handlfd.cli import main  # noqa: E402
from handlfd.simulation.executor import _placed, plan_program, simulate_program  # noqa: E402
from handlfd.simulation.ik import UnreachableError  # noqa: E402
from handlfd.skills.program import Program, program_from_demonstration  # noqa: E402
from handlfd.synth import synthesize  # noqa: E402
from handlfd.workflow import process  # noqa: E402


def _program(sequence: str, seed: int) -> Program:
    syn = synthesize(sequence, seed=seed, noise="clean", hand_rate_hz=30)
    return program_from_demonstration(process(syn.recording).demonstration, syn.labels)


def _step_of(program: Program, skill: str) -> int:
    return next(i for i, s in enumerate(program.steps) if s.skill == skill)


def test_a_glide_that_goes_on_out_of_reach_is_shortened_and_the_task_runs(
    tmp_path: Path, capsys
) -> None:
    program = _program("locate@A,pick_up@B,place", seed=51)
    k = _step_of(program, "locate")
    step = program.steps[k]
    glide = step.params.path_in_object
    # Where the robot stands for the task as demonstrated.
    scene = _placed(SceneConfig(), plan_program(program), program.objects)
    base = np.array(scene.base_xyz[:2])  # type: ignore[index]
    # The demonstrator's hand went on 1.3 m past the object, away from the robot.
    T_obj = program.objects[int(step.object)]  # type: ignore[arg-type]
    away = np.append(T_obj[:2, 3] - base, 0.0)
    away = T_obj[:3, :3].T @ (away / np.linalg.norm(away))  # in the object's frame
    tail = np.repeat(glide[-1:], 40, axis=0)
    tail[:, :3, 3] += np.linspace(0.03, 1.3, 40)[:, None] * away
    program.steps[k] = replace(
        step, params=replace(step.params, path_in_object=np.concatenate([glide, tail]))
    )

    result = simulate_program(program, scene=scene)
    assert result.success, result.objects
    clamped = [e for e in result.events if isinstance(e, ClampedToReach)]
    assert [e.step for e in clamped] == [k + 1], clamped
    # The reach ends at most 0.8 m from the base's axis: at least 0.5 m of the tail goes, and
    # never more than the tail and the lead-in (the glide over the object is kept).
    assert clamped[0].shortened_m > 0.5, clamped
    assert clamped[0].shortened_m < 1.3 + np.sum(
        np.linalg.norm(np.diff(glide[:, :3, 3], axis=0), axis=1)
    )

    # The same program on the command line: it runs, and says what it changed.
    path = program.save(tmp_path / "program.json")
    x, y = base
    assert main(["simulate", str(path), "--out", str(tmp_path / "run"), "--base", f"{x},{y}"]) == 0
    out = capsys.readouterr().out
    assert re.search(rf"step {k + 1} \(locate\) out of the arm's reach: glide shortened", out), out


def test_a_located_object_out_of_reach_is_glided_at_from_as_near_as_the_arm_reaches() -> None:
    program = _program("locate@A,pick_up@B,place", seed=52)
    k = _step_of(program, "locate")
    located = int(program.steps[k].object)  # type: ignore[arg-type]
    others = [T[:2, 3] for m, T in program.objects.items() if m != located]
    away = program.objects[located][:2, 3] - np.mean(others, axis=0)
    dx, dy = 1.2 * away / np.linalg.norm(away)
    moved = program.relocated({located: (float(dx), float(dy), 0.0)})

    scene = _placed(SceneConfig(), plan_program(moved), moved.objects)
    base = scene.base_xyz[:2]  # type: ignore[index]
    phases = plan_program(moved, base_xy=base, base_chosen=True)
    for ph in phases:
        margins = reach_margins(ph.T[:, :3, 3], ph.T[:, :3, :3], base)
        assert margins.min() >= -1e-9, (ph.step, ph.name, margins.min())
    glide = [ph for ph in phases if ph.name == "locate"]
    assert len(glide) == 1 and glide[0].step == k + 1
    assert glide[0].clamped > 0 and glide[0].clamped_m > 0.05, glide[0].clamped_m
    assert all(ph.clamped == 0 for ph in phases if ph.required().any()), "a grasp moved"


def test_a_grasp_out_of_reach_stops_the_task_with_a_sentence_naming_the_step() -> None:
    program = _program("pick_up@A,place,pick_up@B,place", seed=53)
    second = [i for i, s in enumerate(program.steps) if s.skill == "pick_up"][1]
    cube = int(program.steps[second].object)  # type: ignore[arg-type]
    first = int(program.steps[_step_of(program, "pick_up")].object)  # type: ignore[arg-type]
    away = program.objects[cube][:2, 3] - program.objects[first][:2, 3]
    dx, dy = 1.4 * away / np.linalg.norm(away)
    moved = program.relocated({cube: (float(dx), float(dy), 0.0)})
    with pytest.raises(UnreachableError) as err:
        simulate_program(moved)
    message = str(err.value)
    assert re.match(
        rf"step {second + 1} \(pick up cube {cube}\): the .* is out of the arm's reach", message
    ), message
    assert "\n" not in message and "--base" in message


def _base_short_of_the_run_up(full):  # type: ignore[no-untyped-def]
    """A base ahead of push phase ``full``, as far as leaves its 4 cm run-up's start 15 mm
    out of the arm's reach (the cube itself in reach); with the push's direction."""
    from handlfd.simulation.paths import PUSH_SHORT_RUN_UP_M, behind_contact_m

    assert full.goal is not None and full.found is not None and full.object is not None
    low = full.T[:, 2, 3] <= full.T[:, 2, 3].min() + 1e-6
    behind = behind_contact_m(full.T, full.found[full.object], full.goal)
    start = int(np.flatnonzero(low)[0])  # where the 4 cm run-up comes down
    assert behind[start] > 0.03
    d = full.goal[:2, 3] - full.found[full.object][:2, 3]
    d /= np.linalg.norm(d)
    for s in np.arange(0.3, 1.2, 0.001):
        base = tuple(full.goal[:2, 3] + s * d)
        if (
            reach_margins(
                full.T[start : start + 1, :3, 3], full.T[start : start + 1, :3, :3], base
            )[0]
            < -0.015
        ):
            break
    else:
        pytest.fail("no base ahead of the push leaves its run-up's start out of reach")
    margins = reach_margins(full.T[:, :3, 3], full.T[:, :3, :3], base)
    assert margins[low & (behind <= PUSH_SHORT_RUN_UP_M)].min() > 0.005  # the cube in reach
    return base, d


def test_a_push_whose_run_up_is_out_of_reach_comes_down_nearer_the_cube() -> None:
    from handlfd.simulation.paths import PUSH_SHORT_RUN_UP_M, behind_contact_m

    program = _program("push@A", seed=44)
    (full,) = [ph for ph in plan_program(program) if ph.name == "push"]
    base, d = _base_short_of_the_run_up(full)

    phases = plan_program(program, base_xy=base)  # before: "the push is out of the arm's reach"
    (push,) = [ph for ph in phases if ph.name == "push"]
    low = push.T[:, 2, 3] <= push.T[:, 2, 3].min() + 1e-6
    assert behind_contact_m(push.T, full.found[full.object], full.goal)[low].max() < 0.01
    assert reach_margins(push.T[low, :3, 3], push.T[low, :3, :3], base).min() >= 0
    yaw = float(np.arctan2(-d[1], -d[0]))
    result = simulate_program(program, scene=SceneConfig(base_xyz=(*base, 0.0), base_yaw=yaw))
    assert result.success, result.objects
    error = result.objects[str(full.object)]["error_m"]
    assert error < 0.01, result.objects
    # Said as the step fitted to the reach: how much of the run-up went.
    (said,) = [e for e in result.events if isinstance(e, ClampedToReach)]
    assert said.phase == "push" and said.shortened == "run-up"
    assert said.shortened_m == pytest.approx(0.04 - PUSH_SHORT_RUN_UP_M, abs=2e-3)


def test_a_push_planned_again_whose_run_up_is_out_of_reach_comes_down_nearer_the_cube() -> None:
    """The cube stands 2 cm beside where the plan thinks (as a push before it may leave
    it): the push planned again from where it is seen comes down 4 mm behind it, where its
    4 cm run-up is out of reach (before: not planned again; the fingers came down 2 cm
    beside the cube's middle and the cube was pushed on its edge)."""
    from handlfd.simulation.events import PushReplanned, PushResult
    from handlfd.simulation.executor import PUSH_TOL_M, execute
    from handlfd.simulation.paths import PUSH_SHORT_RUN_UP_M

    program = _program("push@A", seed=44)
    (full,) = [ph for ph in plan_program(program) if ph.name == "push"]
    base, d = _base_short_of_the_run_up(full)
    cube = int(full.object)
    aside = 0.02 * np.array([-d[1], d[0]])
    believed = program.relocated({cube: (float(aside[0]), float(aside[1]), 0.0)})
    phases = plan_program(believed, base_xy=base)
    scene = SceneConfig(base_xyz=(*base, 0.0), base_yaw=float(np.arctan2(-d[1], -d[0])))
    expected = {k: T[:3, 3] for k, T in believed.final_poses().items()}
    result = execute(program.objects, phases, mode="test", expected=expected, scene=scene)
    (replanned,) = [e for e in result.events if isinstance(e, PushReplanned)]
    assert replanned.object == cube and abs(replanned.moved_m - 0.02) < 0.002
    (first, *_) = [e for e in result.events if isinstance(e, PushResult)]
    assert first.corrections == 0 and first.error_m <= PUSH_TOL_M, result.events
    # The push that ran is said as fitted to the reach: its run-up cut.
    (said,) = [e for e in result.events if isinstance(e, ClampedToReach)]
    assert said.phase == "push" and said.shortened == "run-up"
    assert said.shortened_m == pytest.approx(0.04 - PUSH_SHORT_RUN_UP_M, abs=2e-3)


@pytest.mark.parametrize("deg", [5.0, 10.0, 15.0])
def test_fingers_leaned_towards_the_base_move_the_wrist_out_by_the_lean(deg: float) -> None:
    """Leaned ``deg`` towards the base, a downward approach axis tilts by ``deg`` in the
    vertical plane through the base: the wrist 0.276 m behind the TCP moves straight away
    from the base by 0.276 sin(deg), the TCP stays, the reach margin grows by about as much
    where the wrist is too near joint 2."""
    from handlfd.simulation.paths import leaned_towards
    from handlfd.simulation.scene import J6_TO_TCP_M, reach_margins

    base, tcp = np.array([-0.25, -0.06]), np.array([0.09, 0.15, 0.03])
    R_up = rotation_from_zy(np.array([0.0, 0.0, -1.0]), np.array([0.0, 1.0, 0.0]))
    R = leaned_towards(base, tcp[:2], deg) @ R_up
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    away = (tcp[:2] - base) / np.linalg.norm(tcp[:2] - base)
    wrist_up, wrist = tcp - J6_TO_TCP_M * R_up[:, 2], tcp - J6_TO_TCP_M * R[:, 2]
    shift = wrist - wrist_up
    assert shift[:2] @ away == pytest.approx(J6_TO_TCP_M * np.sin(np.radians(deg)), rel=1e-9)
    assert abs(shift[:2] @ np.array([-away[1], away[0]])) < 1e-12  # not sideways
    assert np.degrees(np.arccos(-R[2, 2])) == pytest.approx(deg)
    m_up, m = reach_margins(np.stack([tcp, tcp]), np.stack([R_up, R]), tuple(base))
    assert m_up < 0 and m - m_up == pytest.approx(J6_TO_TCP_M * np.sin(np.radians(deg)), abs=0.004)


def test_a_push_inside_the_arms_inner_reach_leans_its_fingers_towards_the_base() -> None:
    """A base beside the push, so near that every pose of the push at the cube has its
    wrist 2-3 cm inside the arm's inner reach upright (before: "the push is out of the
    arm's reach"): the fingers lean towards the base, the least of PUSH_LEANS_DEG that
    reaches, the cube ends on its target, and the step is said fitted to the reach."""
    from handlfd.simulation.paths import PUSH_LEANS_DEG

    program = _program("push@A", seed=44)
    (full,) = [ph for ph in plan_program(program) if ph.name == "push"]
    assert full.goal is not None and full.found is not None and full.object is not None
    low = full.T[:, 2, 3] <= full.T[:, 2, 3].min() + 1e-6
    mid = 0.5 * (full.goal[:2, 3] + full.found[full.object][:2, 3])
    d = full.goal[:2, 3] - full.found[full.object][:2, 3]
    side = np.array([-d[1], d[0]]) / np.linalg.norm(d)
    for s in np.arange(0.6, 0.2, -0.001):
        base = tuple(mid + s * side)
        if reach_margins(full.T[low, :3, 3], full.T[low, :3, :3], base).min() < -0.02:
            break
    else:
        pytest.fail("no base beside the push puts it inside the arm's inner reach")

    phases = plan_program(program, base_xy=base)
    (push,) = [ph for ph in phases if ph.name == "push"]
    assert push.leaned_deg in PUSH_LEANS_DEG
    at = push.T[:, 2, 3] <= push.T[:, 2, 3].min() + 1e-6
    assert reach_margins(push.T[at, :3, 3], push.T[at, :3, :3], base).min() >= 0
    yaw = float(np.arctan2(*(mid - np.array(base))[::-1]))
    result = simulate_program(program, scene=SceneConfig(base_xyz=(*base, 0.0), base_yaw=yaw))
    assert result.success and result.objects[str(full.object)]["error_m"] < 0.01, result.objects
    (said,) = [e for e in result.events if isinstance(e, ClampedToReach)]
    assert said.phase == "push" and said.leaned_deg == push.leaned_deg
    assert "fingers leaned" in said.sentence()
