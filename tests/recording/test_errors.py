"""Every bad input gets one clear sentence naming the file, the place and the fix."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from handlfd.cli import main
from handlfd.errors import LabelsError, RecordingError
from handlfd.recording import (
    FRAME_FILE,
    HAND_FILE,
    LABELS_FILE,
    OBJECT_FILE,
    read_recording,
    recording_limits,
    validate_recording,
)


def _lines(path: Path) -> list[str]:
    return path.read_text().splitlines()


def _write_lines(path: Path, lines: list[str]) -> None:
    path.write_text("\n".join(lines) + "\n")


def _expect(folder: Path, *fragments: str, validate: bool = False) -> str:
    with pytest.raises(RecordingError) as info:
        rec = read_recording(folder)
        if validate:
            validate_recording(rec)
    message = str(info.value)
    for fragment in fragments:
        assert fragment in message, message
    return message


def test_wrong_column_count(written_recording: Path) -> None:
    path = written_recording / HAND_FILE
    lines = _lines(path)
    lines[9] = lines[9] + ",0.5"
    _write_lines(path, lines)
    _expect(written_recording, HAND_FILE, "line 10", "106 columns", "expected 105")


def test_truncated_last_row(written_recording: Path) -> None:
    path = written_recording / OBJECT_FILE
    text = path.read_text()
    path.write_text(text[: len(text) - 57])  # cut in the middle of the last row
    _expect(written_recording, OBJECT_FILE, "expected 40", "truncated")


def test_text_in_number_field(written_recording: Path) -> None:
    path = written_recording / HAND_FILE
    lines = _lines(path)
    fields = lines[4].split(",")
    fields[43] = "abc"  # keypoint 8 (index tip), field y
    lines[4] = ",".join(fields)
    _write_lines(path, lines)
    _expect(
        written_recording,
        HAND_FILE,
        "line 5",
        "column 44",
        "index tip",
        "field y",
        "'abc'",
        "not a number",
    )


def test_decreasing_time_stamps(written_recording: Path) -> None:
    path = written_recording / FRAME_FILE
    lines = _lines(path)
    lines[20], lines[21] = lines[21], lines[20]
    _write_lines(path, lines)
    _expect(written_recording, FRAME_FILE, "line 22", "goes back", "non-decreasing")


def test_empty_file(written_recording: Path) -> None:
    (written_recording / OBJECT_FILE).write_text("")
    _expect(written_recording, OBJECT_FILE, "is empty")


def test_binary_file(written_recording: Path) -> None:
    (written_recording / FRAME_FILE).write_bytes(bytes(range(256)) * 4)
    _expect(written_recording, FRAME_FILE, "binary")


def test_missing_file_and_folder(tmp_path: Path, written_recording: Path) -> None:
    (written_recording / HAND_FILE).unlink()
    _expect(written_recording, HAND_FILE, "does not exist")
    with pytest.raises(RecordingError, match="does not exist"):
        read_recording(tmp_path / "nowhere")
    with pytest.raises(RecordingError, match="is a file"):
        read_recording(written_recording / OBJECT_FILE)


def test_block_id_mismatch(written_recording: Path) -> None:
    path = written_recording / HAND_FILE
    lines = _lines(path)
    fields = lines[2].split(",")
    fields[5 * 3 + 1] = "7"  # block 3 claims to be keypoint 7
    lines[2] = ",".join(fields)
    _write_lines(path, lines)
    _expect(written_recording, "line 3", "block 3", "keypoint 7")


def _zero_marker(folder: Path, marker: int) -> None:
    for name, width in ((FRAME_FILE, 8), (OBJECT_FILE, 5)):
        path = folder / name
        rows = np.loadtxt(path, delimiter=",").reshape(-1, 8, width)
        rows[:, marker] = 0.0
        np.savetxt(path, rows.reshape(rows.shape[0], -1), delimiter=",", fmt="%.8f")


def test_reference_marker_never_seen_is_a_limit_not_an_error(
    written_recording: Path, capsys
) -> None:
    _zero_marker(written_recording, 0)
    rec = validate_recording(read_recording(written_recording))  # processable
    limits = " ".join(recording_limits(rec))
    assert "reference marker 0 is never seen" in limits and "table plane" in limits
    assert main(["inspect", str(written_recording)]) == 0
    said = " ".join(capsys.readouterr().err.split())
    assert "reference marker 0 is never seen" in said


def test_no_marker_at_all_is_a_hand_only_recording(written_recording: Path) -> None:
    for m in range(8):
        _zero_marker(written_recording, m)
    rec = validate_recording(read_recording(written_recording))
    limits = " ".join(recording_limits(rec))
    assert "no object marker" in limits and "hand-only" in limits and "camera frame" in limits


def test_too_few_hand_samples(written_recording: Path) -> None:
    path = written_recording / HAND_FILE
    _write_lines(path, _lines(path)[:12])
    (written_recording / LABELS_FILE).unlink()
    msg = _expect(written_recording, "has 12 hand samples", "at least 30", validate=True)
    assert "of 12 rows" in msg


def _edit_labels(folder: Path, edit) -> None:
    path = folder / LABELS_FILE
    data = json.loads(path.read_text())
    edit(data["segments"])
    path.write_text(json.dumps(data))


def test_labels_overlap(written_recording: Path) -> None:
    def edit(segs):
        segs[1]["start"] -= 0.5

    _edit_labels(written_recording, edit)
    with pytest.raises(LabelsError, match="segments 1 and 2 overlap"):
        read_recording(written_recording)


def test_labels_gap(written_recording: Path) -> None:
    def edit(segs):
        segs[2]["start"] += 0.3

    _edit_labels(written_recording, edit)
    with pytest.raises(LabelsError, match="segments 2 and 3 leave a gap"):
        read_recording(written_recording)


def test_labels_unknown_skill(written_recording: Path) -> None:
    def edit(segs):
        segs[0]["skill"] = "juggle"

    _edit_labels(written_recording, edit)
    with pytest.raises(LabelsError, match="unknown skill 'juggle'; known skills are pick_up"):
        read_recording(written_recording)


def test_labels_not_covering_the_hand_stream(written_recording: Path) -> None:
    def edit(segs):
        segs[-1]["end"] -= 1.0

    _edit_labels(written_recording, edit)
    with pytest.raises(LabelsError, match="the last segment ends at"):
        read_recording(written_recording)


def test_labels_not_json(written_recording: Path) -> None:
    (written_recording / LABELS_FILE).write_text("{not json")
    with pytest.raises(LabelsError, match="not valid JSON"):
        read_recording(written_recording)


def test_zero_norm_quaternion_and_origin_keypoint_are_repaired(written_recording: Path) -> None:
    before = read_recording(written_recording)
    path = written_recording / FRAME_FILE
    rows = np.loadtxt(path, delimiter=",").reshape(-1, 8, 8)
    seen = np.flatnonzero(rows[:, 0, 0] != 0)[:3]
    rows[seen, 0, 4:8] = 0.0  # observed block, quaternion of zero norm
    np.savetxt(path, rows.reshape(rows.shape[0], -1), delimiter=",", fmt="%.8f")
    hpath = written_recording / HAND_FILE
    hand = np.genfromtxt(hpath, delimiter=",").reshape(-1, 21, 5)
    hand[[4, 9], 8, 2:5] = 0.0  # index tip exactly at the origin
    np.savetxt(hpath, hand.reshape(hand.shape[0], -1), delimiter=",", fmt="%.6f")
    after = read_recording(written_recording)
    assert after.repairs.zero_norm_quaternions == 3
    assert after.repairs.origin_keypoints == 2
    assert not after.frame_seen[seen, 0].any()
    assert before.frame_seen[seen, 0].all()
    assert np.all(np.isnan(after.keypoints[[4, 9], 8]))
    validate_recording(after)  # still usable


def test_cli_prints_one_sentence_and_exits_2(written_recording: Path, capsys) -> None:
    path = written_recording / HAND_FILE
    lines = _lines(path)
    lines[1] = lines[1][:-10]
    _write_lines(path, lines)
    status = main(["inspect", str(written_recording)])
    err = capsys.readouterr().err
    assert status == 2
    assert "handlfd: error:" in err and "line 2" in err
    assert "Traceback" not in err
