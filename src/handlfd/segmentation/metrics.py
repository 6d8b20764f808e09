"""Temporal action segmentation metrics (Lea et al. 2017) and boundary scores.

- frame accuracy: share of time (sampled on a uniform grid) with the right skill;
- segmental edit score: 100 x (1 - Levenshtein(pred, truth) / max(len)) over
  the sequences of segment labels;
- F1@k: segments matched greedily by IoU >= k (same label), F1 of the matches;
- boundary precision / recall / F1: a predicted boundary is right when a true
  one lies within ``tolerance_s`` (each true boundary matched once).

Segments without a skill (the baselines' ``state`` output) compare by their
``state`` key instead.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from handlfd.recording.labels import Labels, Segment


def _label(seg: Segment) -> str:
    if seg.skill is not None:
        return str(seg.skill)
    return str(seg.extra.get("state", "none"))


def frame_labels(labels: Labels, t: np.ndarray) -> np.ndarray:
    """The label of each time."""
    names = np.array([_label(s) for s in labels], dtype=object)
    return names[labels.index_at(t)]


def frame_accuracy(truth: Labels, pred: Labels, rate_hz: float = 30.0) -> float:
    t0, t1 = truth.segments[0].start, truth.segments[-1].end
    t = np.arange(t0, t1, 1.0 / rate_hz)
    return float(np.mean(frame_labels(truth, t) == frame_labels(pred, t)))


def _levenshtein(a: Sequence[str], b: Sequence[str]) -> int:
    d = np.arange(len(b) + 1)
    for i, x in enumerate(a, 1):
        prev, d[0] = d[0], i
        for j, y in enumerate(b, 1):
            cur = min(d[j] + 1, d[j - 1] + 1, prev + (x != y))
            prev, d[j] = d[j], cur
    return int(d[-1])


def _merge_runs(labels: Labels) -> list[tuple[str, float, float]]:
    """Segments with neighbours of the same label merged (as Lea et al. score them)."""
    out: list[tuple[str, float, float]] = []
    for seg in labels:
        name = _label(seg)
        if out and out[-1][0] == name:
            out[-1] = (name, out[-1][1], seg.end)
        else:
            out.append((name, seg.start, seg.end))
    return out


def edit_score(truth: Labels, pred: Labels) -> float:
    """Segmental edit score in [0, 100]."""
    a = [s[0] for s in _merge_runs(truth)]
    b = [s[0] for s in _merge_runs(pred)]
    return float(100.0 * (1.0 - _levenshtein(a, b) / max(len(a), len(b), 1)))


def f1_at(truth: Labels, pred: Labels, overlap: float) -> float:
    """F1 at IoU threshold ``overlap`` (0.1, 0.25, 0.5), in [0, 1]."""
    tr = _merge_runs(truth)
    pr = _merge_runs(pred)
    used = np.zeros(len(tr), dtype=bool)
    tp = 0
    for name, a, b in pr:
        best, best_j = 0.0, -1
        for j, (tn, ta, tb) in enumerate(tr):
            if tn != name or used[j]:
                continue
            inter = max(0.0, min(b, tb) - max(a, ta))
            union = max(b, tb) - min(a, ta)
            iou = inter / union if union > 0 else 0.0
            if iou > best:
                best, best_j = iou, j
        if best_j >= 0 and best >= overlap:
            used[best_j] = True
            tp += 1
    fp = len(pr) - tp
    fn = len(tr) - tp
    return float(2 * tp / (2 * tp + fp + fn)) if tp else 0.0


def boundary_scores(truth: Labels, pred: Labels, tolerance_s: float = 0.5) -> dict[str, float]:
    """Precision, recall and F1 of the inner boundaries within ``tolerance_s``."""
    tb = np.array([s.start for s in truth.segments[1:]])
    pb = np.array([s.start for s in pred.segments[1:]])
    if tb.size == 0 and pb.size == 0:
        return {"precision": 1.0, "recall": 1.0, "f1": 1.0}
    used = np.zeros(tb.size, dtype=bool)
    tp = 0
    for b in pb:
        d = np.abs(tb - b)
        d[used] = np.inf
        if d.size and d.min() <= tolerance_s:
            used[int(np.argmin(d))] = True
            tp += 1
    precision = tp / pb.size if pb.size else 0.0
    recall = tp / tb.size if tb.size else 0.0
    f1 = 2 * precision * recall / (precision + recall) if precision + recall else 0.0
    return {"precision": float(precision), "recall": float(recall), "f1": float(f1)}


def evaluate(truth: Labels, pred: Labels) -> dict[str, float]:
    """All metrics of one prediction against the truth."""
    out = {
        "frame_accuracy": frame_accuracy(truth, pred),
        "edit": edit_score(truth, pred),
        "f1@10": f1_at(truth, pred, 0.10),
        "f1@25": f1_at(truth, pred, 0.25),
        "f1@50": f1_at(truth, pred, 0.50),
    }
    b = boundary_scores(truth, pred)
    out.update({f"boundary_{k}": v for k, v in b.items()})
    return out
