"""The typed events and step records of a run: each gives exactly the dict execution.json
holds (keys in their order), and reads back from it."""

from __future__ import annotations

import json

import pytest

from handlfd.simulation import events as ev
from handlfd.simulation.result import ExecutionResult, StepRecord

#: One event of every kind with the dict execution.json holds for it (as the executor and
#: the workflow wrote them before the events were typed).
CASES = [
    (
        ev.RobotBase(t=0.0, base_xyz=(0.1, -0.4, 0.0), base_yaw_deg=90.0),
        {"t": 0.0, "event": "robot base", "base_xyz": [0.1, -0.4, 0.0], "base_yaw_deg": 90.0},
    ),
    (ev.ArmTableCollision(t=1.5), {"t": 1.5, "event": "arm-table collision"}),
    (
        ev.PhaseStart(t=0.3, object=2, phase="pick_up", generated=True),
        {"t": 0.3, "event": "start pick_up", "object": 2, "generated": True},
    ),
    (
        ev.PhaseStart(t=0.3, object=None, phase="corrective push 1"),
        {"t": 0.3, "event": "start corrective push 1", "object": None},
    ),
    (
        ev.ClampedToReach(
            t=2.0, step=3, phase="locate", object=7, poses=4, moved_m=0.01, shortened_m=0.0
        ),
        {
            "t": 2.0,
            "event": "clamped to reach",
            "step": 3,
            "phase": "locate",
            "object": 7,
            "poses": 4,
            "moved_m": 0.01,
            "shortened_m": 0.0,
            "leaned_deg": 0.0,
        },
    ),
    (
        ev.Clearance(t=3.0, phase="place", object=3, least_m=0.0328, planned_m=None),
        {
            "t": 3.0,
            "event": "clearance",
            "phase": "place",
            "object": 3,
            "least_m": 0.0328,
            "planned_m": None,
        },
    ),
    (
        ev.Waited(t=2.75, wait_for="grasp", secure=True, waited_s=0.2, object=3),
        {"t": 2.75, "event": "grasp secure", "waited_s": 0.2, "object": 3},
    ),
    (
        ev.Waited(t=9.0, wait_for="release", secure=False, waited_s=3.0, object=None),
        {"t": 9.0, "event": "release timeout", "waited_s": 3.0, "object": None},
    ),
    (
        ev.CorrectionOutOfReach(t=4.0, object=6, correction="regrasp approach", reason="far"),
        {
            "t": 4.0,
            "event": "correction out of reach",
            "object": 6,
            "correction": "regrasp approach",
            "reason": "far",
        },
    ),
    (
        ev.CorrectionBlocked(
            t=4.0, object=6, correction="corrective push 1", reason="near", error_m=0.0128
        ),
        {
            "t": 4.0,
            "event": "correction blocked",
            "object": 6,
            "correction": "corrective push 1",
            "reason": "near",
            "error_m": 0.0128,
        },
    ),
    (
        ev.CorrectivePush(t=5.0, object=2, attempt=1, error_m=0.02, leaned_deg=10.0),
        {
            "t": 5.0,
            "event": "corrective push",
            "object": 2,
            "attempt": 1,
            "error_m": 0.02,
            "leaned_deg": 10.0,
        },
    ),
    (
        ev.CorrectivePlace(t=5.2, object=2, error_m=0.0119),
        {"t": 5.2, "event": "corrective place", "object": 2, "error_m": 0.0119},
    ),
    (
        ev.PushLeaned(t=5.4, object=3, step=7, clears=2, leaned_deg=20.0),
        {"t": 5.4, "event": "push leaned", "object": 3, "step": 7, "clears": 2, "leaned_deg": 20.0},
    ),
    (
        ev.PushReplanned(t=5.5, object=2, moved_m=0.0123),
        {"t": 5.5, "event": "push replanned", "object": 2, "moved_m": 0.0123},
    ),
    (
        ev.PushResult(t=6.0, object=2, error_m=0.004, corrections=1),
        {"t": 6.0, "event": "push result", "object": 2, "error_m": 0.004, "corrections": 1},
    ),
    (
        ev.GraspRetry(t=7.0, object=2, attempt=2, reason="nothing"),
        {"t": 7.0, "event": "grasp retry", "object": 2, "attempt": 2, "reason": "nothing"},
    ),
    (
        ev.DroppedOffTable(t=8.0, object=5),
        {"t": 8.0, "event": "dropped off the table", "object": 5},
    ),
    (
        ev.DmpGoalErrors(t=0.0, segments=(ev.GoalError("pick_up", 3, 0.0002),)),
        {
            "t": 0.0,
            "event": "dmp goal errors",
            "segments": [{"skill": "pick_up", "object": 3, "goal_error_m": 0.0002}],
        },
    ),
    (
        ev.TpgmmGoalErrors(t=0.0, segments=(ev.GoalError("move_to", None, 0.01),)),
        {
            "t": 0.0,
            "event": "tpgmm goal errors",
            "segments": [{"skill": "move_to", "object": None, "goal_error_m": 0.01}],
        },
    ),
]


@pytest.mark.parametrize(("event", "data"), CASES, ids=[d["event"] for _, d in CASES])
def test_an_event_gives_the_json_of_execution_json_and_reads_back(
    event: ev.Event, data: dict
) -> None:
    got = event.to_json()
    assert json.dumps(got) == json.dumps(data)  # the same keys in the same order
    back = ev.event_from_json(json.loads(json.dumps(data)))
    assert type(back) is type(event) and back == event
    assert event.name == data["event"]


def test_an_event_of_no_known_kind_is_refused() -> None:
    with pytest.raises(ValueError, match="no event is named 'teleported'"):
        ev.event_from_json({"t": 0.0, "event": "teleported"})
    with pytest.raises(ValueError, match="without a name"):
        ev.event_from_json({"t": 0.0})


def test_a_step_fitted_to_the_reach_says_what_was_cut_and_pulled() -> None:
    def said(**kw: object) -> str:
        base = dict(t=2.0, step=4, object=7, poses=0, moved_m=0.0, shortened_m=0.0)
        return ev.ClampedToReach(**{**base, **kw}).sentence()  # type: ignore[arg-type]

    assert said(phase="push", shortened_m=0.036, poses=3, moved_m=0.0123) == (
        "step 4 (push) out of the arm's reach: run-up shortened by 36 mm, "
        "3 poses pulled into reach by up to 12 mm"
    )
    assert said(phase="locate", shortened_m=0.08) == (
        "step 4 (locate) out of the arm's reach: glide shortened by 80 mm"
    )
    assert said(phase="push", leaned_deg=10.0) == (
        "step 4 (push) out of the arm's reach: fingers leaned 10 deg towards the robot base"
    )


def test_events_are_frozen() -> None:
    event = ev.PushResult(t=6.0, object=2, error_m=0.004, corrections=1)
    with pytest.raises(AttributeError):
        event.error_m = 0.0  # type: ignore[misc]


def test_a_result_writes_its_events_and_steps_as_execution_json_holds_them() -> None:
    step = StepRecord(
        step=1,
        what="pick up cube 3",
        motion="dmp (corrected)",
        motion_note=None,
        generated_end_error_m=0.012,
        end_error_m=0.002,
        reached=True,
    )
    want_step = {
        "step": 1,
        "what": "pick up cube 3",
        "motion": "dmp (corrected)",
        "motion_note": None,
        "generated_end_error_m": 0.012,
        "end_error_m": 0.002,
        "reached": True,
    }
    result = ExecutionResult(
        mode="program",
        success=True,
        objects={},
        path_length_m=1.0,
        sim_time_s=2.0,
        wall_time_s=0.5,
        events=[event for event, _ in CASES],
        steps=[step],
    )
    got = result.to_json()
    assert json.dumps(got["events"]) == json.dumps([data for _, data in CASES])
    assert json.dumps(got["steps"]) == json.dumps([want_step])
    assert StepRecord.from_json(want_step) == step
