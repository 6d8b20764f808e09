"""Reference frames without marker 0: the table plane of the object markers, or the
camera frame (hand-only recordings), and the hand-only path through processing and
segmentation."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from handlfd.cli import main
from handlfd.errors import RecordingError
from handlfd.recording import Recording
from handlfd.segmentation.api import segment_demonstration
from handlfd.segmentation.metrics import structure_problems
from handlfd.synth import Synthesized
from handlfd.vocabulary import default_skill_config
from handlfd.workflow import process
from tests.conftest import synth_cached

HEIGHT_ATOL_M = 0.01


def _without_markers(rec: Recording, markers: list[int]) -> Recording:
    frame_t, frame_p, frame_q = rec.frame_t.copy(), rec.frame_p.copy(), rec.frame_q.copy()
    marker_t, marker_p = rec.marker_t.copy(), rec.marker_p.copy()
    for arr in (frame_t, frame_p, frame_q, marker_t, marker_p):
        arr[:, markers] = np.nan
    return replace(
        rec, frame_t=frame_t, frame_p=frame_p, frame_q=frame_q, marker_t=marker_t,
        marker_p=marker_p, labels=None,
    )  # fmt: skip


def _truth_height(syn: Synthesized, t: np.ndarray) -> np.ndarray:
    return np.interp(t, syn.truth.t, syn.truth.p_ref_tcp[:, 2])


@pytest.fixture(scope="module")
def scenario() -> Synthesized:
    return synth_cached("scenario1", 21, "realistic", 15.0)


def test_without_marker_0_heights_come_from_the_table_plane(scenario: Synthesized) -> None:
    processed = process(_without_markers(scenario.recording, [0]))
    ref = processed.reference
    assert ref.kind == "table_plane" and "table plane" in (ref.note or "")
    demo = processed.demonstration
    ok = np.isfinite(demo.p_ref_tcp[:, 2])
    dz = demo.p_ref_tcp[ok, 2] - _truth_height(scenario, demo.t[ok])
    assert np.median(np.abs(dz)) < HEIGHT_ATOL_M
    # The cubes stand on that table: their markers 6 cm up while they rest.
    resting = demo.obj_source == 1
    assert np.median(np.abs(demo.p_ref_obj[..., 2][resting] - 0.06)) < HEIGHT_ATOL_M


def test_without_any_marker_the_camera_frame_is_levelled_by_camera_up(
    scenario: Synthesized,
) -> None:
    processed = process(scenario.hand_only())
    assert processed.reference.kind == "camera"
    assert "from meta.json" in (processed.reference.note or "")
    demo = processed.demonstration
    ok = np.isfinite(demo.p_ref_tcp[:, 2])
    dz = demo.p_ref_tcp[ok, 2] - _truth_height(scenario, demo.t[ok])
    # z = 0 sits at the lowest the hand reaches, not at the table: heights agree up to a shift.
    assert np.median(np.abs(dz - np.median(dz))) < HEIGHT_ATOL_M
    # The object features are absent, not zeros that look real.
    assert demo.object_ids.size == 0 and np.all(demo.target_object == 0)
    for name in ("object_speed", "moving_object", "proximity", "tcp_in_object", "object_height"):
        assert np.all(np.isnan(demo.feature(name))), name
    assert np.all(np.isfinite(demo.feature("hand_speed")))


def test_a_bad_camera_up_is_one_sentence(scenario: Synthesized) -> None:
    rec = _without_markers(scenario.recording, list(range(8)))
    with pytest.raises(RecordingError, match="camera_up must be three numbers"):
        process(replace(rec, meta={"camera_up": [0, 0]}))


def test_a_hand_only_recording_is_cut_into_rises_and_approaches(scenario: Synthesized) -> None:
    rec = scenario.hand_only()
    demo = process(rec).demonstration
    labels = segment_demonstration(demo)
    labels.check_covers(float(rec.hand_t[0]), float(rec.hand_t[-1]))
    assert all(s.object is None for s in labels)
    assert default_skill_config().sequence_problem(list(labels.skills)) is None
    assert not {"stack", "push"} & set(labels.skills)  # onto what? of what?
    assert structure_problems(labels, scenario.truth.t, scenario.truth.p_ref_tcp[:, 2]) == []
    # Every rise of the demonstration is found: as many rise segments as the truth has.
    rises = {"move_to", "move_with"}
    assert sum(s.skill in rises for s in labels) == sum(s.skill in rises for s in scenario.labels)


def test_process_and_segment_say_the_frame_once(
    scenario: Synthesized, tmp_path: Path, capsys
) -> None:
    from handlfd.recording import write_recording

    folder = tmp_path / "r"
    write_recording(_without_markers(scenario.recording, list(range(8))), folder)
    assert main(["process", str(folder), "--out", str(tmp_path / "run")]) == 0
    said = " ".join(capsys.readouterr().err.split())
    assert said.count("no marker is ever seen (a hand-only recording)") == 1
    report = json.loads((tmp_path / "run" / "processing.json").read_text())
    assert report["reference"]["kind"] == "camera"
    assert report["objects"] == {}
    assert main(["report", str(tmp_path / "run")]) == 0
    html = (tmp_path / "run" / "report.html").read_text()
    assert "a hand-only recording" in html
    out = tmp_path / "segments.json"
    assert main(["segment", str(folder), "--out", str(out)]) == 0
    said = " ".join(capsys.readouterr().err.split())
    assert said.count("no marker is ever seen") == 1
    labels = json.loads(out.read_text())["segments"]
    assert labels and all(s["object"] is None for s in labels)
