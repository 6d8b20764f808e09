"""Every real recording in ../shared/data is imported, processed and segmented.

FPHA (Garcia-Hernando et al., CVPR 2018; research use): real 21-keypoint hand skeletons of
Subject_1, no markers. Hand-only: processed in the camera frame, cut into rises and
approaches by the hand alone. Asserted: the grammar, the structure (every rise its own
move_to / move_with, no segment spanning two), and that the gripper frame turns no faster
than a plain palm-based frame built on the raw keypoints (it stays continuous while the
fingers close).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from handlfd.cli import main
from handlfd.geometry import matrix_from_quat
from handlfd.mapping import angular_speed, palm_frame_from_keypoints
from handlfd.recording import read_recording
from handlfd.segmentation.api import segment_demonstration
from handlfd.segmentation.metrics import structure_problems
from handlfd.skills import default_skill_config
from handlfd.workflow import process
from tests.conftest import shared_data_dir

DATA = shared_data_dir()
SEQUENCES = sorted((DATA / "fpha").glob("*/*/*/skeleton.txt")) if DATA else []

pytestmark = pytest.mark.skipif(not SEQUENCES, reason="needs ../shared/data (FPHA sequences)")


def peak_angular_speed_ratio(rec, demo) -> float:  # type: ignore[no-untyped-def]
    """Peak angular speed of the TCP frame over that of the raw palm frame."""
    ok = np.all(np.isfinite(demo.q_ref_tcp), axis=1)
    ours = np.nanmax(angular_speed(demo.t[ok], matrix_from_quat(demo.q_ref_tcp[ok])))
    palm = np.nanmax(angular_speed(rec.hand_t, palm_frame_from_keypoints(rec.keypoints)))
    return float(ours / palm)


@pytest.mark.parametrize(
    "skeleton", SEQUENCES, ids=["/".join(p.parts[-4:-1]) for p in SEQUENCES] or None
)
def test_a_real_hand_only_recording_processes_and_segments(skeleton: Path, tmp_path: Path) -> None:
    folder = tmp_path / "rec"
    assert main(["import", "fpha", str(skeleton), "--out", str(folder)]) == 0
    meta = json.loads((folder / "meta.json").read_text())
    assert any("reference marker 0" in x for x in meta["lacks"])
    assert any("object markers" in x for x in meta["lacks"])
    rec = read_recording(folder)
    processed = process(rec)
    assert processed.reference.kind == "camera"
    demo = processed.demonstration
    assert np.all(np.isfinite(demo.p_ref_tcp)) and np.all(np.isfinite(demo.q_ref_tcp))
    assert peak_angular_speed_ratio(rec, demo) <= 1.0
    labels = segment_demonstration(demo)
    labels.check_covers(float(rec.hand_t[0]), float(rec.hand_t[-1]))
    assert default_skill_config().sequence_problem(list(labels.skills)) is None
    assert all(s.object is None for s in labels)
    assert structure_problems(labels, demo.t, demo.p_ref_tcp[:, 2]) == []


@pytest.mark.parametrize("method", ["rules", "finger", "proximity"])
def test_every_baseline_cuts_a_hand_only_recording(method: str, tmp_path: Path) -> None:
    """The rule-based baseline once took object 0 of a recording without objects."""
    folder = tmp_path / "rec"
    assert main(["import", "fpha", str(SEQUENCES[0]), "--out", str(folder)]) == 0
    demo = process(read_recording(folder)).demonstration
    labels = segment_demonstration(demo, method=method)  # type: ignore[arg-type]
    labels.check_covers(float(demo.t[0]), demo.end)
    # No object to come near: the proximity baseline has nothing to cut at.
    assert len(labels.segments) >= (1 if method == "proximity" else 2)
    assert all(s.object is None for s in labels)
    if method == "rules":  # the others cut without naming skills (thesis 4.1's baselines)
        assert default_skill_config().sequence_problem(list(labels.skills)) is None
