"""The task program: derived from a demonstration, JSON round trip, checks, relocation."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from handlfd.skills.program import Program, ProgramError, program_from_demonstration, schema_text
from handlfd.workflow import process
from tests.conftest import synth_cached


@pytest.fixture(scope="module")
def program() -> Program:
    syn = synth_cached("scenario1", 61, "clean", 30.0)
    return program_from_demonstration(process(syn.recording).demonstration, syn.labels)


def test_program_matches_the_demonstration(program) -> None:
    syn = synth_cached("scenario1", 61, "clean", 30.0)
    assert [s.skill for s in program.steps] == list(syn.labels.skills)
    final = program.final_poses()
    for k, marker in enumerate(syn.truth.object_ids):
        np.testing.assert_allclose(final[int(marker)][:3, 3], syn.truth.p_ref_obj[-1, k], atol=0.01)
    stack = next(s for s in program.steps if s.skill == "stack")
    assert stack.params.onto in program.objects


def test_json_round_trip_and_schema(tmp_path: Path, program) -> None:
    path = program.save(tmp_path / "program.json")
    back = Program.load(path)
    assert [(s.skill, s.object) for s in back.steps] == [(s.skill, s.object) for s in program.steps]
    for a, b in zip(back.final_poses().values(), program.final_poses().values(), strict=True):
        np.testing.assert_allclose(a, b, atol=1e-5)
    schema = json.loads(schema_text())
    assert schema["$id"] == "handlfd.program/1"
    jsonschema = pytest.importorskip("jsonschema")
    jsonschema.validate(json.loads(path.read_text()), schema)


@pytest.mark.parametrize(
    ("edit", "fragment"),
    [
        (lambda d: d["steps"][0].update(object=9), "does not list"),
        (lambda d: d["steps"].pop(1), "may not come after 'pick_up'"),
        (lambda d: d["steps"][0].update(skill="juggle"), "unknown skill 'juggle'"),
        (lambda d: d["steps"][0].pop("grasp"), "lacks its parameter 'grasp'"),
        (lambda d: d.update(schema="other"), "not a handlfd program"),
    ],
)
def test_a_bad_program_gets_a_clear_error(tmp_path: Path, program, edit, fragment) -> None:
    data = json.loads(json.dumps(program.to_json()))
    edit(data)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ProgramError, match=fragment):
        Program.load(path)


def test_relocation_keeps_grasps_in_the_object_frame_and_follows_stacks(program) -> None:
    # Scenario 1: A is picked and placed, then B stacked on A.
    first = program.steps[0]
    placed = next(s for s in program.steps if s.skill == "place")
    moved = program.relocated({first.object: (-0.03, 0.02, 15.0)})
    before, after = program.final_poses(), moved.final_poses()
    np.testing.assert_allclose(moved.steps[0].params.grasp, first.params.grasp)  # same grasp
    np.testing.assert_allclose(
        after[placed.object], before[placed.object], atol=1e-12
    )  # target stays
    # Scenario 3: A stacked on B, which nothing else moves: moving B moves the stack.
    syn = synth_cached("scenario3", 62, "clean", 30.0)
    prog3 = program_from_demonstration(process(syn.recording).demonstration, syn.labels)
    stacked = next(s for s in prog3.steps if s.skill == "stack")
    lower = stacked.params.onto
    moved3 = prog3.relocated({lower: (0.05, -0.04, 30.0)})
    b3, a3 = prog3.final_poses(), moved3.final_poses()
    np.testing.assert_allclose(
        a3[stacked.object][:3, 3] - a3[lower][:3, 3],
        (moved3.objects[lower][:3, :3] @ prog3.objects[lower][:3, :3].T)
        @ (b3[stacked.object][:3, 3] - b3[lower][:3, 3]),
        atol=1e-9,
    )
    assert np.linalg.norm(a3[stacked.object][:2, 3] - b3[stacked.object][:2, 3]) > 0.04
    with pytest.raises(ProgramError, match="cannot move object 9"):
        program.relocated({9: (0.0, 0.0, 0.0)})


def test_an_early_set_down_boundary_still_targets_where_the_object_comes_to_rest() -> None:
    # The segmenter's error seen on a 15 Hz recording: the set-down segment ends while the cube
    # is still carried, and is called a place though the cube ends up on another one.
    from handlfd.recording import Labels, Segment

    syn = synth_cached("scenario1", 61, "clean", 30.0)
    segs = list(syn.labels)
    j = next(i for i, s in enumerate(segs) if s.skill == "stack")
    cut = segs[j].start + 0.4 * (segs[j].end - segs[j].start)
    segs[j] = Segment("place", segs[j].object, segs[j].start, cut)
    segs[j + 1] = Segment(segs[j + 1].skill, segs[j + 1].object, cut, segs[j + 1].end)
    demo = process(syn.recording).demonstration
    program = program_from_demonstration(demo, Labels(tuple(segs)))
    assert program.steps[j].skill == "stack"
    final = program.final_poses()
    for k, marker in enumerate(syn.truth.object_ids):
        np.testing.assert_allclose(final[int(marker)][:3, 3], syn.truth.p_ref_obj[-1, k], atol=0.01)


def test_a_locate_glide_near_the_table_measures_the_object_length() -> None:
    from handlfd.skills.program import locate_length

    # Textbook: low glide, up over an 8 cm stretch at the top, down behind it.
    x = np.linspace(-0.12, 0.09, 200)
    z = np.where(np.abs(x) <= 0.04, 0.02, -0.035)
    rel = np.column_stack([x, np.zeros_like(x), z])
    assert locate_length(rel) == pytest.approx(0.08, abs=0.003)
    flat = rel.copy()
    flat[:, 2] = 0.03  # over the top at one height: nothing measured
    assert locate_length(flat) is None

    from handlfd.synth import synthesize

    measured = []
    for seed in range(1, 9):
        syn = synthesize("locate@3", seed=seed, hand_rate_hz=(8.0, 15.0, 30.0)[seed % 3])
        program = program_from_demonstration(process(syn.recording).demonstration, syn.labels)
        step = next(s for s in program.steps if s.skill == "locate")
        length = getattr(step.params, "measured_length_m", None)
        if length is not None:
            measured.append(length)
            assert program.object_sizes()[3] == pytest.approx(length / 2)
    # A 6 cm cube is 6-8.5 cm long along a glide; the hand's margins add up to 3 cm.
    assert len(measured) >= 3
    assert all(0.06 <= m <= 0.14 for m in measured), measured


def test_a_push_goes_to_where_the_cube_comes_to_rest() -> None:
    """Harsh noise at 30 Hz, seed 191301: the push of cube 5 is cut 0.5 s early, where its
    noisy track overshoots by 2 cm as the hand lets go. The pushed pose is the cube's pose
    at rest after the push (the median over up to 1 s), not the one at the cut."""
    from handlfd.segmentation.api import segment_demonstration
    from handlfd.synth import synthesize

    syn = synthesize("scenario4", seed=191301, noise="harsh", hand_rate_hz=30)
    demo = process(syn.recording).demonstration
    labels = segment_demonstration(demo)
    assert [s.skill for s in labels.segments] == [s.skill for s in syn.labels.segments]
    final = program_from_demonstration(demo, labels).final_poses()[5]
    truth = syn.truth.p_ref_obj[-1, list(syn.truth.object_ids).index(5)]
    assert np.linalg.norm(final[:2, 3] - truth[:2]) < 0.01


def test_a_set_down_goes_to_where_the_cube_is_seen_resting() -> None:
    """Harsh noise at 4 Hz, seed 688101 of the unseen-recordings bench: cube 5's marker is
    lost as the hand sets it onto cube 3 and seen again 3 s later. The rest filled over the
    gap copies the smoother's overshoot at its edge, 3.9 cm off its base: stacked there
    the robot's cube fell off. The stack's target is where the cube is seen resting."""
    from handlfd.segmentation.api import segment_demonstration
    from handlfd.synth import synthesize

    syn = synthesize("scenario2", seed=688101, noise="harsh", hand_rate_hz=4)
    demo = process(syn.recording).demonstration
    k = demo.object_index(5)
    lost = (demo.t > 9.3) & (demo.t < 11.8)
    assert not demo.obj_observed[lost, k].any()  # the marker is not seen after the set-down
    labels = segment_demonstration(demo)
    program = program_from_demonstration(demo, labels)
    (stack,) = [s for s in program.steps if s.skill == "stack"]
    assert (stack.object, stack.params.onto) == (5, 3)
    ids = list(syn.truth.object_ids)
    truth = syn.truth.p_ref_obj[-1, ids.index(5)]
    final = program.final_poses()[5]
    assert np.linalg.norm(final[:2, 3] - truth[:2]) < 0.01
