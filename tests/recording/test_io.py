"""Round trips of every file of a recording folder, and the format's reading rules."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from handlfd.geometry import matrix_from_quat
from handlfd.recording import (
    FRAME_FILE,
    HAND_FILE,
    LABELS_FILE,
    META_FILE,
    OBJECT_FILE,
    read_labels,
    read_recording,
    validate_recording,
    write_recording,
)
from handlfd.recording.format import THESIS_AXIS_REMAP
from handlfd.synth import TRUTH_FILE, Truth

# Written with 6 decimals (micrometres) and quaternions with 8.
POS_ATOL_M = 1e-6
TIME_ATOL_S = 1e-6
QUAT_ATOL = 1e-7


def _assert_same_stream(a, b):
    np.testing.assert_allclose(a.hand_t, b.hand_t, atol=TIME_ATOL_S, rtol=0)
    np.testing.assert_allclose(a.keypoint_t, b.keypoint_t, atol=TIME_ATOL_S, rtol=0)
    np.testing.assert_array_equal(np.isnan(a.keypoints), np.isnan(b.keypoints))
    np.testing.assert_allclose(a.keypoints, b.keypoints, atol=POS_ATOL_M, rtol=0)
    for name in ("marker_t", "frame_t"):
        np.testing.assert_array_equal(np.isnan(getattr(a, name)), np.isnan(getattr(b, name)))
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), atol=TIME_ATOL_S, rtol=0)
    np.testing.assert_allclose(a.marker_p, b.marker_p, atol=POS_ATOL_M, rtol=0)
    np.testing.assert_allclose(a.frame_p, b.frame_p, atol=POS_ATOL_M, rtol=0)
    np.testing.assert_allclose(a.frame_q, b.frame_q, atol=QUAT_ATOL, rtol=0)


def test_round_trip_every_file(tmp_path: Path, scenario1_realistic) -> None:
    demo = scenario1_realistic
    folder = demo.write(tmp_path / "rec")
    for name in (HAND_FILE, OBJECT_FILE, FRAME_FILE, LABELS_FILE, META_FILE, TRUTH_FILE):
        assert (folder / name).is_file(), name
    back = read_recording(folder)
    _assert_same_stream(demo.recording, back)
    assert back.labels == demo.labels
    assert back.meta == json.loads(json.dumps(demo.meta))
    truth = Truth.load(folder / TRUTH_FILE)
    for key in truth.__dataclass_fields__:
        np.testing.assert_array_equal(getattr(truth, key), getattr(demo.truth, key))
    # Writing what was read gives the same files again (quaternions are renormalised
    # on reading, so coordinate_frame.csv is compared as numbers).
    again = write_recording(back, tmp_path / "again")
    for name in (HAND_FILE, OBJECT_FILE, LABELS_FILE, META_FILE):
        assert (again / name).read_bytes() == (folder / name).read_bytes(), name
    np.testing.assert_allclose(
        np.loadtxt(again / FRAME_FILE, delimiter=","),
        np.loadtxt(folder / FRAME_FILE, delimiter=","),
        atol=QUAT_ATOL,
        rtol=0,
    )


def test_column_counts_of_written_files(written_recording: Path) -> None:
    for name, n in ((HAND_FILE, 105), (OBJECT_FILE, 40), (FRAME_FILE, 64)):
        first = (written_recording / name).read_text().splitlines()[0]
        assert len(first.split(",")) == n


def test_zero_blocks_are_unobserved_and_nan_keypoints_keep_their_stamp(
    written_recording: Path,
) -> None:
    rec = read_recording(written_recording)
    # Unused markers are zero blocks in every row.
    rows = np.loadtxt(written_recording / FRAME_FILE, delimiter=",").reshape(-1, 8, 8)
    unused = [m for m in range(1, 8) if m not in rec.object_ids]
    assert unused
    assert np.all(rows[:, unused] == 0.0)
    assert not rec.frame_seen[:, unused].any()
    # A NaN keypoint block keeps t and k.
    hand = np.genfromtxt(written_recording / HAND_FILE, delimiter=",").reshape(-1, 21, 5)
    nan_blocks = np.isnan(hand[..., 2])
    assert nan_blocks.any(), "realistic noise should leave some keypoints unestimated"
    assert np.all(np.isfinite(hand[nan_blocks][:, :2]))
    assert np.all(hand[nan_blocks][:, 1] == np.nonzero(nan_blocks)[1])


def test_header_row_is_ignored(written_recording: Path) -> None:
    before = read_recording(written_recording)
    for name, block in (
        (HAND_FILE, ["t", "k", "x", "y", "z"]),
        (OBJECT_FILE, ["t", "m", "x", "y", "z"]),
        (FRAME_FILE, ["t", "tx", "ty", "tz", "qx", "qy", "qz", "qw"]),
    ):
        path = written_recording / name
        n = {HAND_FILE: 21, OBJECT_FILE: 8, FRAME_FILE: 8}[name]
        header = ",".join(f"{f}{i}" for i in range(n) for f in block)
        path.write_text(header + "\n" + path.read_text())
    after = read_recording(written_recording)
    _assert_same_stream(before, after)
    assert after.repairs.header_rows == 3


def test_empty_fields_and_crlf_are_read(tmp_path: Path, written_recording: Path) -> None:
    path = written_recording / HAND_FILE
    lines = path.read_text().splitlines()
    fields = lines[3].split(",")
    fields[2:5] = ["", "", ""]  # keypoint 0 x, y, z empty = not estimated
    lines[3] = ",".join(fields)
    path.write_text("\r\n".join(lines) + "\r\n")
    rec = read_recording(written_recording)
    assert np.all(np.isnan(rec.keypoints[3, 0]))
    assert np.isfinite(rec.keypoint_t[3, 0])


def test_per_block_time_stamps_are_kept(written_recording: Path) -> None:
    path = written_recording / OBJECT_FILE
    rows = np.loadtxt(path, delimiter=",").reshape(-1, 8, 5)
    seen = rows[:, 0, 0] != 0
    r = int(np.flatnonzero(seen)[5])
    rows[r, 0, 0] += 0.004  # marker 0 stamped 4 ms after the others in that row
    np.savetxt(path, rows.reshape(rows.shape[0], -1), delimiter=",", fmt="%.6f")
    rec = read_recording(written_recording)
    others = rec.marker_t[r, 1:][np.isfinite(rec.marker_t[r, 1:])]
    assert rec.marker_t[r, 0] == pytest.approx(others[0] + 0.004, abs=1e-9)


def test_thesis_axis_remap(written_recording: Path) -> None:
    plain = read_recording(written_recording)
    remapped = read_recording(written_recording, axis_remap="thesis")
    M = THESIS_AXIS_REMAP
    np.testing.assert_allclose(remapped.keypoints, plain.keypoints @ M.T, atol=1e-12)
    seen = plain.frame_seen
    R_plain = matrix_from_quat(plain.frame_q[seen])
    R_new = matrix_from_quat(remapped.frame_q[seen])
    np.testing.assert_allclose(R_new, M @ R_plain, atol=1e-9)
    assert np.allclose(np.linalg.det(R_new), 1.0)


def test_labels_file_round_trip(tmp_path: Path, scenario1_realistic) -> None:
    from handlfd.recording import write_labels

    path = tmp_path / "labels.json"
    write_labels(scenario1_realistic.labels, path)
    data = json.loads(path.read_text())
    assert data["schema"] == "handlfd.segments/1"
    assert [s["skill"] for s in data["segments"]][:3] == ["pick_up", "move_with", "place"]
    assert read_labels(path) == scenario1_realistic.labels


def test_valid_recording_validates(written_recording: Path) -> None:
    rec = validate_recording(read_recording(written_recording))
    assert rec.n_hand_samples > 100
    assert set(rec.object_ids) == set(
        int(i) for i in json.loads((written_recording / META_FILE).read_text())["objects"]
    )
