"""One forward model of the task (Program.states): where every object ends after every
step is written once, and the simulated robot leaves the objects there, relocated or not."""

from __future__ import annotations

import os
from dataclasses import replace

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")
pytest.importorskip("mujoco", reason="simulation tests need the sim extra (MuJoCo)")

from handlfd.generalization.relocation import relocation_problems
from handlfd.simulation.executor import simulate_program
from handlfd.skills.program import CUBE_SIZE_M, Program, program_from_demonstration
from handlfd.synth import SCENARIOS, synthesize
from handlfd.workflow import process

POS_ATOL_M = 1e-9
SUCCESS_M = 0.02


def _program(sequence: str, seed: int, noise: str = "clean") -> Program:
    syn = synthesize(sequence, seed=seed, noise=noise, hand_rate_hz=30)  # type: ignore[arg-type]
    return program_from_demonstration(process(syn.recording).demonstration, syn.labels)


def _ids(program: Program, skill: str) -> list[int]:
    return [int(s.object) for s in program.steps if s.skill == skill]  # type: ignore[arg-type]


def test_a_stack_rests_on_its_base_whatever_height_the_demonstration_measured() -> None:
    program = _program("pick_up@A,stack@A:B", seed=31)
    top, base = _ids(program, "stack")[0], program.steps[2].params.onto
    # A foreign demonstrator's marker read 9.5 cm high when the cube was stacked.
    stack = program.steps[2]
    high = stack.params.target_in_onto.copy()
    high[2, 3] += 0.095
    program.steps[2] = replace(stack, params=replace(stack.params, target_in_onto=high))
    moved = program.relocated({base: (0.06, -0.04, 20.0)})
    final = moved.final_poses()
    assert final[top][2, 3] == pytest.approx(final[base][2, 3] + CUBE_SIZE_M, abs=POS_ATOL_M)
    result = simulate_program(moved)
    assert result.success, result.objects
    assert result.objects[str(top)]["error_m"] < 0.01


def test_a_stack_of_three_and_a_push_of_a_placed_cube() -> None:
    three = _program("pick_up@A,stack@A:B,pick_up@C,stack@C:A", seed=32)
    first, second = _ids(three, "stack")
    final = three.final_poses()
    heights = sorted(round(float(T[2, 3]), 6) for T in final.values())[-3:]
    assert heights == pytest.approx([CUBE_SIZE_M, 2 * CUBE_SIZE_M, 3 * CUBE_SIZE_M])
    assert final[second][2, 3] == pytest.approx(3 * CUBE_SIZE_M)
    result = simulate_program(three)
    assert result.success, result.objects

    pushed = _program("pick_up@A,place,push@A", seed=33)
    states = pushed.states()
    cube = _ids(pushed, "push")[0]
    placed, after = states[3].poses[cube], states[-1].poses[cube]
    assert np.linalg.norm(placed[:2, 3] - pushed.steps[2].params.target[:2, 3]) < 1e-9
    assert np.linalg.norm(after[:2, 3] - placed[:2, 3]) > 0.04  # pushed from where it was put
    result = simulate_program(pushed)
    assert result.success, result.objects


@pytest.mark.parametrize("scenario", list(SCENARIOS))
def test_relocations_of_every_kind_end_where_the_forward_model_says(scenario: str) -> None:
    program = _program(scenario, seed=34 + list(SCENARIOS).index(scenario), noise="realistic")
    handled = sorted({int(s.object) for s in program.steps if s.object is not None})
    tried = 0
    for marker in handled:  # the picked, the base of a stack, the pushed, the located cube
        for move in ((0.05, -0.04, 20.0), (-0.05, 0.05, -25.0), (0.06, 0.04, 10.0)):
            if not relocation_problems(program, {marker: move}):
                break
        else:
            continue
        moved = program.relocated({marker: move})
        tried += 1
        result = simulate_program(moved)
        assert result.success, (scenario, marker, move, result.objects)
        for k, T in moved.final_poses().items():
            assert np.allclose(result.objects[str(k)]["expected_position"], T[:3, 3], atol=1e-4)
    assert tried >= 2


def test_moves_the_task_cannot_take_are_refused_with_the_step() -> None:
    program = _program("scenario4", seed=37, noise="realistic")
    problems = relocation_problems(program, {2: (0.05, -0.04, 20.0)})
    assert any("step 7 (push) would push object 7 within" in p for p in problems), problems
    assert "off the table" in relocation_problems(program, {2: (5.0, 5.0, 0.0)})[0]
    assert "must be numbers" in relocation_problems(program, {2: (float("nan"), 0.0, 0.0)})[0]


def _relocation_bench_program(seed: int) -> Program:
    """A program as bench_relocation makes it (8 Hz, realistic noise, HMM segments)."""
    from handlfd.segmentation.api import segment_demonstration

    syn = synthesize("scenario4", seed=seed, hand_rate_hz=8.0)
    demo = process(syn.recording).demonstration
    labels = segment_demonstration(demo)
    return program_from_demonstration(demo, labels)


def test_a_move_that_leaves_a_cube_where_the_fingers_push_from_is_refused() -> None:
    """bench_relocation seed 24300: cube 4 moved 12.7 cm, 11 cm in front of cube 6 along
    its push; the fingers came down behind cube 4 onto cube 6 and pushed it 4 cm away."""
    program = _relocation_bench_program(24300)
    problems = relocation_problems(program, {4: (-0.009, -0.127, 9.0)})
    assert any("behind object 4 onto object 6" in p for p in problems), problems
    assert not _push_approach_before_moves(program)


def _push_approach_before_moves(program: Program) -> list[str]:
    """The demonstrated task's own pushes are not refused (no move, no problem)."""
    return relocation_problems(program, {})


def test_a_push_beside_a_moved_stack_leans_its_palm_clear_of_the_stack() -> None:
    """bench_relocation --seed 40000, scenario 2 (seed 40102, 30 Hz): cube 4 moved 4.6 cm,
    cube 2 stacked onto it, then cube 3 pushed from 5.7 cm beside the stack. Upright, the
    palm (6.5 cm above the TCP) came down 1.1 cm into the top cube at every turn and
    run-up and knocked it 14 cm off. The fingers lean towards the stack (20 degrees), the
    palm and the wrist away: every cube ends where the task puts it, and the run says so."""
    from handlfd import workflow
    from handlfd.simulation.events import PushLeaned

    syn = synthesize("scenario2", seed=40102, hand_rate_hz=30.0)
    taught = workflow.teach(syn.recording)
    assert [(s.skill, s.object) for s in taught.labels.segments][4:7] == [
        ("stack", 2), ("move_to", 2), ("push", 3),
    ]  # fmt: skip
    result = workflow.run(workflow.adapt(taught, {4: (-0.0456, -0.0010, 11.7)}, motion="planner"))
    (leaned,) = [e for e in result.events if isinstance(e, PushLeaned)]
    assert (leaned.object, leaned.clears) == (3, 2) and leaned.leaned_deg <= 25.0
    assert "towards cube 2" in leaned.sentence()
    assert result.success and max(v["error_m"] for v in result.objects.values()) < 0.01


def test_a_push_planned_again_beside_a_stack_leans_its_palm_clear_of_it() -> None:
    """The same relocation, planned as if cube 3 stood 2 cm off: the push planned again on
    where it is seen passes the stack as closely as the one above, and was not made (its
    palm blocked at every turn and run-up); the plan's push knocked the top cube 8.8 cm
    off. Planned again leaned towards the stack, it is made, and the stack stays."""
    from handlfd import workflow
    from handlfd.simulation.events import PushLeaned, PushReplanned
    from handlfd.simulation.executor import execute, plan_program

    syn = synthesize("scenario2", seed=40102, hand_rate_hz=30.0)
    moved = workflow.teach(syn.recording).program.relocated({4: (-0.0456, -0.0010, 11.7)})
    believed = moved.relocated({3: (0.02, 0.0, 0.0)})
    expected = {k: T[:3, 3] for k, T in believed.final_poses().items()}
    result = execute(moved.objects, plan_program(believed), mode="test", expected=expected)
    kinds = [type(e) for e in result.events if getattr(e, "object", None) == 3]
    assert PushReplanned in kinds and PushLeaned in kinds, kinds
    assert result.success and result.objects["2"]["error_m"] < 0.01, result.objects


def test_a_push_with_a_cube_close_behind_it_runs_up_short() -> None:
    """The same task with cube 6 moved 11.8 cm to 8.2 cm behind cube 4 (the planner asked
    directly, without the relocation check): the fingers come down 4 mm behind cube 4
    instead of 4 cm, and cube 6 stays where it is (it was knocked 4.4 cm)."""
    moved = _relocation_bench_program(24300).relocated({6: (-0.020, 0.118, -20.0)})
    result = simulate_program(moved)
    assert result.objects["6"]["error_m"] < 0.01 and result.success, result.objects
