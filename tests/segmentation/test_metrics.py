"""Segmentation metrics on hand-made cases."""

from __future__ import annotations

import pytest

from handlfd.recording.labels import labels_from_segments
from handlfd.segmentation.metrics import (
    boundary_scores,
    edit_score,
    evaluate,
    f1_at,
    frame_accuracy,
)

TRUTH = labels_from_segments(
    [
        ("pick_up", 1, 0.0, 2.0),
        ("move_with", 1, 2.0, 3.0),
        ("place", 1, 3.0, 5.0),
        ("move_to", 1, 5.0, 6.0),
    ]
)


def test_identical_segmentation_is_perfect() -> None:
    m = evaluate(TRUTH, TRUTH)
    assert m["frame_accuracy"] == pytest.approx(1.0)
    assert m["edit"] == 100.0 and m["f1@50"] == 1.0 and m["boundary_f1"] == 1.0


def test_shifted_boundary_costs_frames_not_edit() -> None:
    pred = labels_from_segments(
        [
            ("pick_up", 1, 0.0, 2.3),
            ("move_with", 1, 2.3, 3.0),
            ("place", 1, 3.0, 5.0),
            ("move_to", 1, 5.0, 6.0),
        ]
    )
    assert frame_accuracy(TRUTH, pred) == pytest.approx(1 - 0.3 / 6, abs=0.01)
    assert edit_score(TRUTH, pred) == 100.0
    assert boundary_scores(TRUTH, pred, 0.5)["f1"] == 1.0
    assert boundary_scores(TRUTH, pred, 0.2)["recall"] == pytest.approx(2 / 3)


def test_inserted_segment_costs_edit_and_f1() -> None:
    pred = labels_from_segments(
        [
            ("pick_up", 1, 0.0, 1.0),
            ("locate", 2, 1.0, 2.0),
            ("move_with", 1, 2.0, 3.0),
            ("place", 1, 3.0, 5.0),
            ("move_to", 1, 5.0, 6.0),
        ]
    )
    assert edit_score(TRUTH, pred) == pytest.approx(80.0)
    # pick_up [0, 1] vs [0, 2]: IoU 0.5, matched at 0.5 but not above.
    assert f1_at(TRUTH, pred, 0.5) == pytest.approx(2 * 4 / (2 * 4 + 1 + 0))
    assert f1_at(TRUTH, pred, 0.6) < f1_at(TRUTH, pred, 0.5)
