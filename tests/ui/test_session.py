"""The application without the browser: corrections, relocation, Run and exports."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from handlfd.errors import HandlfdError
from handlfd.recording.labels import labels_from_segments
from handlfd.segmentation.edit import (
    EditRefused,
    change_segment,
    merge_segments,
    move_boundary,
    segment_problems,
    split_segment,
)
from handlfd.ui.session import Session, locate
from tests.capture.scenes import needs_photo

LABELS = labels_from_segments(
    [
        ("pick_up", 3, 0.0, 4.0),
        ("move_with", 3, 4.0, 5.0),
        ("place", 3, 5.0, 8.0),
        ("move_to", 3, 8.0, 9.0),
    ]
)


def test_edits_follow_the_grammar_and_say_why_not() -> None:
    with pytest.raises(EditRefused, match=r"'place' may not come after 'pick_up'"):
        change_segment(LABELS, 1, "place", 3)
    with pytest.raises(EditRefused, match="unknown skill 'wave'"):
        change_segment(LABELS, 1, "wave", 3)
    assert change_segment(LABELS, 3, "move_to", 2).segments[3].object == 2

    moved = move_boundary(LABELS, 2, 4.5)
    assert (moved.segments[1].end, moved.segments[2].start) == (4.5, 4.5)
    with pytest.raises(EditRefused, match=r"must stay between 4\.00 s and 8\.00 s"):
        move_boundary(LABELS, 2, 8.5)
    with pytest.raises(EditRefused, match=r"at least 0\.1 s"):
        move_boundary(LABELS, 2, 4.05)
    with pytest.raises(EditRefused, match="first segment starts with the recording"):
        move_boundary(LABELS, 0, 1.0)

    # A split needs a skill the grammar allows there; merging it back restores the segments.
    with pytest.raises(EditRefused, match="'pick_up' may not come after 'pick_up'"):
        split_segment(LABELS, 0, 2.0, "pick_up", 3)
    split = split_segment(LABELS, 3, 8.5, "push", 2)
    assert [s.skill for s in split] == ["pick_up", "move_with", "place", "move_to", "push"]
    assert merge_segments(split, 3).segments == LABELS.segments
    with pytest.raises(EditRefused, match="not inside segment 1"):
        split_segment(LABELS, 0, 4.5, "move_with", 3)
    with pytest.raises(EditRefused, match="last one"):
        merge_segments(LABELS, 3)
    with pytest.raises(EditRefused, match="no segment 9"):
        merge_segments(LABELS, 8)


@pytest.fixture()
def session(written_recording: Path) -> Session:
    return Session(written_recording)


def test_corrections_are_saved_to_labels_json_and_rederive_the_program(
    session: Session, written_recording: Path
) -> None:
    original = (written_recording / "labels.json").read_bytes()
    assert session.labels_source == "labels.json"
    skills = [s.skill for s in session.labels]
    with pytest.raises(EditRefused, match="grammar"):
        session.change(1, "stack", session.labels.segments[1].object)
    assert (written_recording / "labels.json").read_bytes() == original  # refused: untouched
    assert not (session.workdir / "program.json").exists()

    seg = session.labels.segments[2]  # a place: its start moves 0.3 s later
    before = session.program.steps[1].duration_s
    session.move_start(2, seg.start + 0.3)
    saved = json.loads((written_recording / "labels.json").read_text())
    assert saved["source"] == "handlfd ui"
    assert [s["skill"] for s in saved["segments"]] == skills
    assert saved["segments"][2]["start"] == pytest.approx(seg.start + 0.3)
    assert (written_recording / "labels.orig.json").read_bytes() == original  # kept once
    program = json.loads((session.workdir / "program.json").read_text())
    assert [s["skill"] for s in program["steps"]] == skills
    assert session.program.steps[1].duration_s == pytest.approx(before + 0.3, abs=0.05)

    session.undo()
    again = json.loads((written_recording / "labels.json").read_text())
    assert again["segments"][2]["start"] == pytest.approx(seg.start)
    assert (written_recording / "labels.orig.json").read_bytes() == original
    # Reopened, the corrected labels are what the application shows.
    assert [s.skill for s in Session(written_recording).labels] == skills


def test_objects_are_placed_on_free_table_only(session: Session) -> None:
    ids = session.object_ids()
    a, b = ids[0], ids[1]
    xa, ya, yawa = session.pose(a)
    xb, yb, _ = session.pose(b)
    with pytest.raises(HandlfdError, match="off the table"):
        session.place_object(a, 2.0, 0.0, 0.0)
    with pytest.raises(HandlfdError, match=f"would overlap object {b}"):
        session.place_object(a, xb + 0.03, yb, 0.0)
    with pytest.raises(HandlfdError, match="there is no object 99"):
        session.place_object(99, 0.0, 0.0, 0.0)
    assert session.moves == {}
    session.place_object(a, xa + 0.04, ya - 0.02, yawa + 15)
    assert session.moves[a] == pytest.approx((0.04, -0.02, 15.0))
    assert session.pose(a) == pytest.approx((xa + 0.04, ya - 0.02, yawa + 15))
    session.reset_objects()
    assert session.moves == {}


def test_run_adapts_simulates_and_exports(session: Session) -> None:
    pytest.importorskip("mujoco", reason="the sim extra is not installed")
    marker = session.object_ids()[-1]
    x, y, yaw = session.pose(marker)
    session.place_object(marker, x + 0.05, y + 0.03, yaw - 20)
    with pytest.raises(HandlfdError, match="press Run first"):
        session.export("trajectory")
    seen: list[float] = []
    outcome = session.run(lambda f, m: seen.append(f), video=False)
    assert outcome.result.success, outcome.result.objects
    assert seen == sorted(seen) and seen[-1] == 1.0 and len(seen) > 10
    # The robot's run starts with the moved cube where it was put.
    body = outcome.robot.cube_bodies[marker]
    assert outcome.robot.xpos[0, body, :2] == pytest.approx([x + 0.05, y + 0.03], abs=0.04)
    assert len(outcome.robot.geoms) > 10 and outcome.robot.duration > 5
    files = {p.relative_to(outcome.folder).as_posix() for p in outcome.folder.rglob("*")}
    assert {"run.json", "segments.json", "program.json", "adapted/execution.json"} <= files
    assert "adapted/joint_trajectory.csv" in files

    name, content = session.export("program")
    exported = json.loads(content)
    assert name == "program.json" and exported["meta"]["relocated"] == {
        str(marker): pytest.approx([0.05, 0.03, -20.0])
    }
    name, content = session.export("trajectory")
    rows = np.loadtxt(content.decode().splitlines(), delimiter=",", skiprows=1)
    assert rows.shape[1] == 9 and len(rows) > 100
    with pytest.raises(HandlfdError, match="without video"):
        session.export("video")
    name, content = session.export("report")
    assert name == "report.html" and b"The adapted run" in content
    with pytest.raises(HandlfdError, match="unknown export"):
        session.export("everything")
    assert outcome.folder.name == "run-001" and outcome.folder.parent == session.workdir


def test_locate_finds_recordings_and_run_folders(tmp_path: Path, written_recording: Path) -> None:
    assert locate(written_recording) == (written_recording, None)
    run = tmp_path / "run"
    shutil.copytree(written_recording, run / "recording")
    (run / "run.json").write_text(json.dumps({"recording": "recording"}))
    (run / "segments.json").write_text((written_recording / "labels.json").read_text())
    assert locate(run) == (run / "recording", run / "segments.json")
    session = Session(run)
    assert session.labels_source == "segments.json of the run"
    assert session.workdir == run / "ui"
    with pytest.raises(HandlfdError, match="neither a recording"):
        locate(tmp_path)
    with pytest.raises(HandlfdError, match="is not a folder"):
        locate(tmp_path / "missing")


@needs_photo
def test_record_into_makes_a_recording_the_application_opens(tmp_path: Path) -> None:
    pytest.importorskip("cv2", reason="the capture extra is not installed")
    pytest.importorskip("mediapipe", reason="the capture extra is not installed")
    from handlfd.ui.recorder import record_into
    from tests.capture.test_record import _render

    video = tmp_path / "take.mp4"
    _render(video)
    seen: list[float] = []
    meta = record_into(str(video), tmp_path / "rec", 0, lambda f, m: seen.append(f))
    assert meta["frames"] > 0 and seen
    session = Session(tmp_path / "rec")
    assert session.summary["hand"]["samples"] > 0
    with pytest.raises(HandlfdError, match="camera index"):
        record_into(" ", tmp_path / "other", 5, lambda f, m: None)
    assert not (tmp_path / "other").exists()


def test_record_into_shows_each_skill_while_recording_and_the_session_opens_with_them(
    tmp_path: Path, pushes_video
) -> None:
    from handlfd.ui.recorder import record_into

    video, demo = pushes_video
    n_frames = demo.recording.n_hand_samples
    events: list[tuple[str, object]] = []  # in the order they happened
    meta = record_into(
        str(video),
        tmp_path / "rec",
        0,
        lambda f, what: events.append(("progress", what)),
        lambda segments, now: events.append(("segments", segments)),
    )
    assert meta["live_segmentation"] is None
    first = next(i for i, (kind, _) in enumerate(events) if kind == "segments")
    tracked = sum(1 for kind, what in events[:first] if "frame" in str(what))
    assert tracked < n_frames - 10, (tracked, n_frames)  # long before the last frame
    shown = [seg for kind, batch in events if kind == "segments" for seg in batch]  # type: ignore[union-attr]
    session = Session(tmp_path / "rec")
    assert session.labels_source == "the segmentation while recording"
    assert [(s.skill, s.object, s.start, s.end) for s in session.labels] == [
        (s.skill, s.object, s.start, s.end) for s in shown
    ]
    assert len(shown) >= 3


def test_ui_command_refuses_what_it_cannot_open(tmp_path: Path, capsys) -> None:
    pytest.importorskip("viser", reason="the ui extra (viser) is not installed")
    from handlfd.cli import main

    assert main(["ui", str(tmp_path / "missing"), "--home", str(tmp_path / "home")]) == 2
    assert "is not a folder" in capsys.readouterr().err
    assert main(["ui", str(tmp_path), "--home", str(tmp_path / "home")]) == 2
    assert "neither a recording" in capsys.readouterr().err


def test_labels_broken_in_two_places_are_mended_one_edit_at_a_time(
    written_recording: Path,
) -> None:
    data = json.loads((written_recording / "labels.json").read_text())
    wrong = [i for i, s in enumerate(data["segments"]) if s["skill"] == "move_with"][:2]
    for i in wrong:
        data["segments"][i]["skill"] = "push"  # push may not follow pick_up
    (written_recording / "labels.json").write_text(json.dumps(data))
    session = Session(written_recording)
    assert session.program is None and "may not come after 'pick_up'" in session.program_problem
    with pytest.raises(HandlfdError, match="correct the segments first"):
        session.object_ids()
    before = len(segment_problems(session.labels))
    last = session.labels.segments[-1]
    with pytest.raises(EditRefused, match="grammar"):  # one more problem: refused
        session.change(len(session.labels) - 1, "stack", last.object)
    obj = session.labels.segments[wrong[0]].object
    session.change(wrong[0], "move_with", obj)  # one place mended: saved, no program yet
    saved = json.loads((written_recording / "labels.json").read_text())
    assert saved["segments"][wrong[0]]["skill"] == "move_with"
    assert 0 < len(segment_problems(session.labels)) < before
    assert session.program is None and "problem(s) left" in session.program_problem
    session.change(wrong[1], "move_with", session.labels.segments[wrong[1]].object)
    assert session.program is not None and session.program_problem is None
    assert (session.workdir / "program.json").is_file()
