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

from collections.abc import Collection, Sequence
from dataclasses import dataclass
from itertools import pairwise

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


# -- structure: where the rises are ---------------------------------------------------------

#: A climb of the TCP by at least this much [m] is a rise for the structure checks ...
RISE_CHECK_M = 0.04
#: ... and the climb ends where the TCP has come down this much [m] from its top.
TURN_M = 0.015


@dataclass(frozen=True)
class Swing:
    """A rise or a fall of a height curve: start, middle and end times [s]."""

    rising: bool
    start: float
    middle: float
    """Where the curve first crosses halfway between the swing's ends."""
    end: float
    height: float
    """Signed change of height [m]."""


def height_swings(t: np.ndarray, z: np.ndarray, turn_m: float = TURN_M) -> list[Swing]:
    """The rises and falls of a height curve, in order and alternating: a zig-zag with
    hysteresis ``turn_m`` (smaller wiggles are part of the swing around them).

    Parameters
    ----------
    t : ndarray, shape (N,)
    z : ndarray, shape (N,)
        Height [m] (the TCP's, in the reference frame); NaN samples are skipped.
    """
    ok = np.isfinite(z)
    t, z = np.asarray(t, dtype=np.float64)[ok], np.asarray(z, dtype=np.float64)[ok]
    pivots: list[int] = []
    trend, lo, hi, ext = 0, 0, 0, 0
    for i in range(1, z.size):
        if trend == 0:
            lo = i if z[i] < z[lo] else lo
            hi = i if z[i] > z[hi] else hi
            if z[hi] - z[lo] >= turn_m:
                pivots.append(min(lo, hi))
                trend, ext = (1, hi) if hi > lo else (-1, lo)
        elif (z[i] - z[ext]) * trend > 0:
            ext = i
        elif (z[ext] - z[i]) * trend >= turn_m:
            pivots.append(ext)
            trend, ext = -trend, i
    if trend:
        pivots.append(ext)
    swings = []
    for a, b in pairwise(pivots):
        rising = bool(z[b] > z[a])
        part = z[a : b + 1] - 0.5 * (z[a] + z[b])
        mid = a + int(np.argmax(part >= 0 if rising else part <= 0))
        swings.append(Swing(rising, float(t[a]), float(t[mid]), float(t[b]), float(z[b] - z[a])))
    return swings


def structure_problems(
    labels: Labels,
    t: np.ndarray,
    z: np.ndarray,
    rising_skills: Collection[str] = ("move_to", "move_with"),
    min_rise_m: float = RISE_CHECK_M,
) -> list[str]:
    """Where a segmentation breaks the motion's structure (empty list: it keeps it).

    Every rise of the TCP (a climb of ``min_rise_m`` or more, :func:`height_swings`)
    lies in a segment of a rising skill, and no segment holds two rises. The one
    exception is a ``locate`` glide that rises over its object and comes down behind
    it within the segment (a hop: the rise and the fall after it both in it, and no
    other rise). A rise is placed by its middle.
    """
    swings = height_swings(t, z)
    segs = list(labels)
    where = labels.index_at(np.array([s.middle for s in swings])) if swings else []
    held: list[list[int]] = [[] for _ in segs]  # the rises (indices into swings) per segment
    for n, (sw, k) in enumerate(zip(swings, where, strict=True)):
        if sw.height >= min_rise_m:
            held[int(k)].append(n)
    problems: list[str] = []
    for seg, rises in zip(segs, held, strict=True):
        if len(rises) > 1:
            problems.append(
                f"the {seg.skill} segment {seg.start:.2f}-{seg.end:.2f} s spans {len(rises)} rises"
            )
        if seg.skill in rising_skills or not rises:
            continue
        n = rises[0]
        fall = swings[n + 1] if n + 1 < len(swings) else None
        if (
            len(rises) == 1
            and seg.skill == "locate"
            and fall is not None
            and fall.middle <= seg.end
        ):
            continue  # the hop of a glide over its object
        for n in rises:
            problems.append(
                f"the rise at {swings[n].start:.2f}-{swings[n].end:.2f} s lies in a {seg.skill} "
                f"segment ({seg.start:.2f}-{seg.end:.2f} s), not a rise of its own"
            )
    return problems
