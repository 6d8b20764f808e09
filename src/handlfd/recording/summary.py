"""What ``handlfd inspect`` reports about a recording."""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np
from numpy.typing import NDArray

from handlfd.recording import format as fmt
from handlfd.recording.recording import (
    Recording,
    nanmedian_rows,
    recording_limits,
    recording_problems,
)


def _rate_hz(t: NDArray[np.float64]) -> float | None:
    t = t[np.isfinite(t)]
    if t.size < 2:
        return None
    d = np.diff(t)
    d = d[d > 0]
    # np.median's value; it would import numpy.ma (its NaN check), which inspect needs not.
    return float(1.0 / nanmedian_rows(d[None])[0]) if d.size else None


def _row_times(t_blocks: NDArray[np.float64]) -> NDArray[np.float64]:
    """One time per row: the median of its observed blocks (NaN when none)."""
    return nanmedian_rows(t_blocks)


def _longest_gap(t_seen: NDArray[np.float64], t_start: float, t_end: float) -> float:
    """Longest stretch [s] without an observation inside [t_start, t_end]."""
    if t_seen.size == 0:
        return max(0.0, t_end - t_start)
    edges = np.concatenate([[t_start], np.sort(t_seen), [t_end]])
    return float(np.max(np.diff(edges)))


def seen_share(rec: Recording, marker: int) -> float:
    """How often ``marker`` was seen: the share of the tracker's pose rows
    (coordinate_frame.csv) with its pose detected (0 without rows). ``handlfd inspect``
    and ``handlfd process`` report this one share."""
    n_rows = rec.frame_t.shape[0]
    return float(rec.frame_seen[:, marker].mean()) if n_rows else 0.0


def summarize(rec: Recording) -> dict[str, Any]:
    """A JSON-ready summary: duration, stream rates, marker visibility, gaps, repairs, labels."""
    hand_rate = _rate_hz(rec.hand_t)
    marker_rows = _row_times(rec.marker_t)
    frame_rows = _row_times(rec.frame_t)
    t0 = float(np.nanmin(np.concatenate([rec.hand_t, marker_rows, frame_rows, [np.inf]])))
    t1 = float(np.nanmax(np.concatenate([rec.hand_t, marker_rows, frame_rows, [-np.inf]])))
    if not np.isfinite(t0):
        t0 = t1 = 0.0
    markers: dict[str, Any] = {}
    n_frames = rec.frame_t.shape[0]
    for m in range(fmt.N_MARKERS):
        seen = rec.frame_seen[:, m]
        seen_pos = rec.marker_seen[:, m]
        if not seen.any() and not seen_pos.any():
            continue
        markers[str(m)] = {
            "role": "reference" if m == fmt.REFERENCE_MARKER else "object",
            "pose_seen_share": seen_share(rec, m),
            "position_seen_share": float(seen_pos.mean()) if seen_pos.size else 0.0,
            "longest_gap_s": _longest_gap(rec.frame_t[seen, m], t0, t1),
        }
    observed = rec.keypoint_observed
    btI = observed[:, fmt.TCP_KEYPOINTS].all(axis=1)
    hand = {
        "samples": rec.n_hand_samples,
        "rate_hz": hand_rate,
        "keypoints_missing_share": float(1.0 - observed.mean()) if observed.size else 1.0,
        "samples_without_B_I_T": int((~btI).sum()),
        "samples_without_any_keypoint": int((~observed.any(axis=1)).sum()),
    }
    labels = None
    if rec.labels is not None:
        counts = Counter(s.skill for s in rec.labels)
        labels = {
            "segments": len(rec.labels),
            "sequence": [s.skill for s in rec.labels],
            "per_skill": dict(counts),
        }
    return {
        "source": rec.source,
        "duration_s": t1 - t0,
        "hand": hand,
        "markers": {
            "rows_object_trajectory": int(rec.marker_t.shape[0]),
            "rows_coordinate_frame": int(n_frames),
            "rate_hz": _rate_hz(frame_rows),
            "per_marker": markers,
        },
        "repairs": rec.repairs.as_dict(),
        "labels": labels,
        "problems": recording_problems(rec),
        "limits": recording_limits(rec),
    }
