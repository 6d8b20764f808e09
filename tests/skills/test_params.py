"""A step's parameters: one frozen class per skill, checked at construction, JSON at the edges."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from handlfd.skills.params import Locate, PickUp, Push, Rise, Stack, StepMotion, params_from_json
from handlfd.skills.program import Program, ProgramError, program_from_demonstration
from handlfd.workflow import process
from tests.conftest import synth_cached


def test_parameters_are_frozen_and_their_arrays_read_only() -> None:
    grasp = np.eye(4)
    pick = PickUp(grasp)
    grasp[0, 3] = 1.0  # the caller's array stays the caller's
    assert pick.grasp[0, 3] == 0.0
    with pytest.raises(ValueError, match="read-only"):
        pick.grasp[0, 3] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        pick.grasp = np.eye(4)  # type: ignore[misc]


@pytest.mark.parametrize(
    ("make", "fragment"),
    [
        (lambda: Push("x", 0.0), "must be numbers, not 'x'"),
        (lambda: Push({"a": 1}, 0.0), "must be numbers"),
        (lambda: Push(np.zeros(3), 0.0), r"shape \(2\)"),
        (lambda: Push(np.array([0.1, np.nan]), 0.0), "finite"),
        (lambda: Push(np.zeros(2), float("inf")), "finite number"),
        (lambda: Rise("high"), "must be a number"),
        (lambda: Stack(float("nan"), np.eye(4)), "marker id, not nan"),
        (lambda: Stack(2.5, np.eye(4)), "marker id, not 2.5"),
        (lambda: Stack(True, np.eye(4)), "marker id"),
        (lambda: Locate(np.eye(4)), r"shape \(n, 4, 4\)"),
    ],
)
def test_a_bad_parameter_is_one_sentence(make, fragment) -> None:
    with pytest.raises(ProgramError, match=fragment):
        make()


def test_json_keys_round_trip_for_every_skill() -> None:
    syn = synth_cached("scenario2", 62, "clean", 30.0)
    program = program_from_demonstration(process(syn.recording).demonstration, syn.labels)
    for step in program.steps:
        item = json.loads(json.dumps(step.to_json()))
        back = params_from_json(step.skill, item, "step")
        assert type(back) is type(step.params)
        for name in step.params.names():
            a, b = getattr(step.params, name), getattr(back, name)
            np.testing.assert_allclose(np.asarray(a, float), np.asarray(b, float), atol=1e-6)


def test_a_step_key_its_skill_does_not_take_is_refused() -> None:
    syn = synth_cached("scenario1", 61, "clean", 30.0)
    program = program_from_demonstration(process(syn.recording).demonstration, syn.labels)
    data = program.to_json()
    data["steps"][0]["gasp"] = data["steps"][0]["grasp"]  # a typo
    with pytest.raises(ProgramError, match="unknown key 'gasp' for a pick_up step"):
        Program.from_json(data)


def test_a_motion_that_is_not_a_dmp_is_one_sentence() -> None:
    with pytest.raises(ProgramError, match=r"step 2: bad 'motion'.*kind"):
        StepMotion.from_json({"kind": "spline"}, "step 2")


def test_a_segment_whose_hand_is_lost_at_its_end_names_the_segment() -> None:
    syn = synth_cached("scenario1", 61, "clean", 30.0)
    demo = process(syn.recording).demonstration
    first = syn.labels.segments[0]  # pick_up: its grasp is read where it ends
    end = int(np.searchsorted(demo.t, first.end))
    p = demo.p_ref_tcp.copy()
    p[max(0, end - 3) : end + 3] = np.nan
    lost = dataclasses.replace(demo, p_ref_tcp=p)
    with pytest.raises(ProgramError, match=r"segment 1 \(pick_up, .* s\): .*not tracked"):
        program_from_demonstration(lost, syn.labels)
