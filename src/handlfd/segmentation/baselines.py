"""The thesis's two comparisons (4.2) and a rule-based peer.

- ``finger``: cut where the fingertip distance crosses its threshold (the
  gripper state with hysteresis); segments carry ``state`` closed / open.
- ``proximity``: cut where the TCP enters or leaves an object's proximity
  sphere; ``state`` near / far.
- ``rules``: what a careful engineer writes in a day: rises of the TCP are
  ``move_to`` / ``move_with`` (by whether an object rises with the hand), the
  approach before a ``move_with`` is ``pick_up``, the one after it ``place`` or
  ``stack`` (by the release height), other approaches ``push`` or ``locate``
  (by whether an object moved).
"""

from __future__ import annotations

import itertools

import numpy as np
from numpy.typing import NDArray

from handlfd.processing.pipeline import Demonstration
from handlfd.recording.labels import Labels, Segment
from handlfd.segmentation.segmenter import finish_labels


def _state_segments(
    demo: Demonstration,
    state: NDArray[np.bool_],
    on: str,
    off: str,
    method: str,
    t_end: float | None,
) -> Labels:
    t = demo.t
    change = np.flatnonzero(np.diff(state.astype(np.int8))) + 1
    edges = [0, *change.tolist(), t.size - 1]
    segs = []
    for a, b in itertools.pairwise(edges):
        if b <= a:
            continue
        segs.append(
            Segment(None, None, float(t[a]), float(t[b]), {"state": on if state[a] else off})
        )
    return finish_labels(segs, demo.end if t_end is None else t_end, {"method": method})


def finger_segments(demo: Demonstration, t_end: float | None = None) -> Labels:
    """Cut at every change of the open/closed finger state."""
    return _state_segments(demo, demo.grip_closed, "closed", "open", "finger", t_end)


def proximity_segments(
    demo: Demonstration, radius_m: float = 0.10, t_end: float | None = None
) -> Labels:
    """Cut where the TCP enters or leaves the proximity sphere of any object."""
    near = np.any(np.nan_to_num(demo.proximity, nan=np.inf) < radius_m, axis=1)
    return _state_segments(demo, near, "near", "far", "proximity", t_end)


def _runs(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(
        zip(np.flatnonzero(d == 1).tolist(), (np.flatnonzero(d == -1) - 1).tolist(), strict=True)
    )


def _tcp_rises(demo: Demonstration) -> list[tuple[int, int]]:
    """The rises of the TCP as ``(start, end)`` sample indices."""
    dt = float(demo.t[1] - demo.t[0])
    z = np.nan_to_num(demo.p_ref_tcp[:, 2])
    vz = np.nan_to_num(demo.v_ref_tcp[:, 2])
    rising = vz > 0.02
    # Close short dips inside a rise, then keep rises that lift the TCP at least 3 cm.
    runs = _runs(rising)
    merged: list[list[int]] = []
    for a, b in runs:
        if merged and (a - merged[-1][1]) * dt < 0.25:
            merged[-1][1] = b
        else:
            merged.append([a, b])
    return [(a, b) for a, b in merged if z[b] - z[a] > 0.03]


def _lifted(demo: Demonstration, a: int, b: int) -> int | None:
    """Index of the object that rises most from sample ``a`` to ``b``, if it rises 2 cm."""
    K = demo.object_ids.size
    heights = demo.p_ref_obj[:, :, 2]
    gain = np.nan_to_num(heights[b] - heights[a], nan=0.0)
    k = int(np.argmax(gain)) if K else -1
    return k if K and gain[k] > 0.02 else None


def _moved(demo: Demonstration, a: int, b: int) -> int | None:
    """Index of the object that slides most from sample ``a`` to ``b``, if it slides 2 cm."""
    if not demo.object_ids.size:
        return None
    d = np.linalg.norm(np.nan_to_num(demo.p_ref_obj[b, :, :2] - demo.p_ref_obj[a, :, :2]), axis=1)
    k = int(np.argmax(d))
    return k if d[k] > 0.02 else None


def _nearest(demo: Demonstration, a: int, b: int) -> int | None:
    """Index of the object the TCP comes nearest to between samples ``a`` and ``b`` (None
    in a hand-only recording)."""
    if not demo.object_ids.size:
        return None
    prox = np.nan_to_num(demo.proximity[a : b + 1], nan=np.inf)
    return int(np.argmin(prox.min(axis=0)))


def _skills_by_rules(
    demo: Demonstration, rises: list[tuple[int, int]]
) -> list[tuple[str, int | None, int, int]]:
    """``(skill, object index, start, end)`` of each rise and of the approach before it,
    and of the approach after the last rise (sample indices; empty segments included)."""
    heights = demo.p_ref_obj[:, :, 2]
    segs: list[tuple[str, int | None, int, int]] = []
    cursor = 0
    held: int | None = None
    for a, b in rises:
        if a > cursor:
            # The approach before this rise.
            k_lift = _lifted(demo, a, b)
            if held is not None:
                high = np.nan_to_num(heights[a, held]) > 0.09
                segs.append(("stack" if high else "place", held, cursor, a))
                held = None
            elif k_lift is not None:
                segs.append(("pick_up", k_lift, cursor, a))
            else:
                k_moved = _moved(demo, cursor, a)
                if k_moved is not None:
                    segs.append(("push", k_moved, cursor, a))
                else:
                    segs.append(("locate", _nearest(demo, cursor, a), cursor, a))
        k_lift = _lifted(demo, a, b)
        if k_lift is not None and (held is None or held == k_lift):
            if not segs or segs[-1][0] != "pick_up":
                segs.append(
                    ("pick_up", k_lift, cursor, a) if a > cursor else ("pick_up", k_lift, a, a)
                )
            segs.append(("move_with", k_lift, a, b))
            held = k_lift
        else:
            prev_obj = segs[-1][1] if segs else None
            segs.append(("move_to", prev_obj, a, b))
        cursor = b
    if cursor < demo.t.size - 1:
        end = demo.t.size - 1
        if held is not None:
            high = np.nan_to_num(heights[end, held]) > 0.09
            segs.append(("stack" if high else "place", held, cursor, end))
        else:
            k_moved = _moved(demo, cursor, end)
            segs.append(
                ("push", k_moved, cursor, end)
                if k_moved is not None
                else ("locate", _nearest(demo, cursor, end), cursor, end)
            )
    return segs


def rule_segments(demo: Demonstration, t_end: float | None = None) -> Labels:
    """The rule-based peer (see module docstring)."""
    t = demo.t
    segs = _skills_by_rules(demo, _tcp_rises(demo))
    out = []
    for skill, k, a, b in segs:
        if b <= a:
            continue
        obj = int(demo.object_ids[k]) if k is not None else None
        out.append(Segment(skill, obj, float(t[a]), float(t[b])))
    return finish_labels(out, demo.end if t_end is None else t_end, {"method": "rules"})
