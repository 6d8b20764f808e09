"""What each candidate segment physically shows, per skill and object (thesis 3.8).

The templates score how a segment looks; this says whether the skill could have
happened at all: an object rises for ``move_with``, slides for ``push``, and so
on. The segmenter adds a strong penalty where the evidence is missing.
``physical_evidence`` reads the objects' markers; ``hand_evidence`` reads only the
fingers, for a recording without objects.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from handlfd.processing.pipeline import Demonstration

FloatArray = NDArray[np.float64]

#: A locate glide passes over its object: the TCP ends at least this far [m] from where the
#: segment began (the hand hovering over a stack it just built is no locate).
LOCATE_TRAVEL_M = 0.06
#: A pushed object slides: its marker rises (or comes down) less than this [m] (a marker's
#: height drifts by up to a centimetre either way with the light, thesis 3.7; a pick lifts it
#: 5 cm or more, a set-down onto another cube brings it down as far).
PUSH_MAX_LIFT_M = 0.025
#: A locate may also be a touch: the TCP ends within this [m] of the object's vertical axis.
TOUCH_RADIUS_M = 0.025
#: ... and the fingers close on it: the aperture ends at least this much [m] below its widest.
TOUCH_CLOSING_M = 0.005
#: A locate glides with the fingers closed (skills.md): thumb and index tips closer than this
#: [m] as it ends (closed on nothing they are 1-3 cm apart; on a cube or open, wider: an
#: approach that pauses over its cube with open fingers is the pick up's, no glide) ...
CLOSED_M = 0.045
#: ... at some moment of its last this many seconds (noise on the fingertips).
CLOSED_END_S = 0.3


def physical_evidence(
    demo: Demonstration,
    idx: NDArray[np.int64],
    pairs: NDArray[np.int64],
    active: NDArray[np.bool_],
    open_end: bool = False,
) -> dict[str, NDArray[np.bool_]]:
    """Per segment and object: is the skill physically possible? ``{skill: (P, K) bool}``.

    pick_up: the object rests, the TCP ends at it and the fingers close; move_with: the
    object rises;
    place / stack: the object comes down (from its highest in the segment), onto the table
    or onto another object;
    move_to: nothing rises with the hand; push: the object slides without being
    lifted or set down; locate: every object rests and the TCP passes over this one,
    travelling 6 cm or more with the fingers closed, or ends centred on it below its top,
    the fingers closing (a touch: nothing lifted).

    The segments that start at one candidate cut are judged together: what depends on the
    start (how far an object went from where it was) is accumulated once from there, what
    does not (how long the TCP glided over an object) is counted once for the recording.

    ``open_end``: the demonstration goes on (online), so a segment that ends with it may
    be a skill that has only begun, judged by what rules it out so far (an object moved
    before a pick up, lifted by a push), not by what ends it (the fingers closing, the
    object sliding or coming down, the glide over it).
    """
    P, K = len(pairs), demo.object_ids.size
    dt = float(demo.t[1] - demo.t[0])
    obj = np.nan_to_num(demo.p_ref_obj)
    prox = np.nan_to_num(demo.proximity, nan=np.inf)
    rel = np.nan_to_num(demo.tcp_in_obj, nan=np.inf)
    tcp_xy = np.nan_to_num(demo.p_ref_tcp[:, :2])
    aperture = demo.aperture
    ev = {
        s: np.zeros((P, K), dtype=bool)
        for s in ("pick_up", "move_with", "place", "stack", "move_to", "push", "locate")
    }
    horizontal = np.linalg.norm(rel[:, :, :2], axis=-1)  # (T, K)
    above = rel[:, :, 2]
    # Gliding over it: low above its top for a while (a transport passing high over
    # a cube is no locate). Counts of samples before each one:
    over = _counts_before((horizontal < 0.04) & (above > 0.005) & (above < 0.07))
    centred = _counts_before(horizontal < 0.025)
    on_other = _on_another_object(obj)  # (T, K)
    closed_end = _closed_lately(aperture, dt)
    # Ending centred on the object below its top, the fingers closing while it is there (a
    # touch, or a grasp that did not hold; a push closes them on the way).
    at = (horizontal < TOUCH_RADIUS_M) & (above < 0.01) & (above > -0.08)
    at_since, widest_since = _runs_with_widest(at, aperture)
    first, last = idx[pairs[:, 0]], idx[pairs[:, 1]]
    for i in np.unique(first[active]).tolist():
        rows = np.flatnonzero(active & (first == i))
        j = last[rows]  # (m,) the segments' last samples
        path_xy, lift, gain, descent = _object_motion(obj, i, j)  # (m, K) each
        rests = (path_xy < 0.03) & (lift < 0.02)
        passes = ((over[j + 1] - over[i]) * dt >= 0.2) & (centred[j + 1] - centred[i] > 0)
        # ... and the fingers close on it (a hand that only hovers there grasps nothing).
        widest = np.fmax.accumulate(aperture[i : int(j.max()) + 1])[j - i]  # (m,)
        closes = (j > i) & (widest - aperture[j] > TOUCH_CLOSING_M)
        begun = (open_end & (pairs[rows, 1] == idx.size - 1))[:, None]  # (m, 1) under way
        ev["pick_up"][rows] = rests & (((prox[j] < 0.08) & closes[:, None]) | begun)
        ev["move_with"][rows] = gain > 0.02
        ev["place"][rows] = ((descent > 0.015) & ~on_other[j]) | begun
        ev["stack"][rows] = ((descent > 0.005) & on_other[j]) | begun
        ev["move_to"][rows] = np.all(lift < 0.02, axis=1, keepdims=True)
        ev["push"][rows] = (
            ((path_xy > 0.025) | begun) & (lift < PUSH_MAX_LIFT_M) & (descent < PUSH_MAX_LIFT_M)
        )
        # ... and a glide travels: it passes over the object from one side to the other.
        travel = np.where(j > i, np.linalg.norm(tcp_xy[j] - tcp_xy[i], axis=-1), 0.0)
        # The touch: the last run of `at` up to the end, from the segment's start at most.
        since = np.maximum(at_since[j], i)  # (m, K)
        run_widest = np.where(at_since[j] >= i, widest_since[j], widest[:, None])
        touches = at[j] & (since < j[:, None]) & (run_widest - aperture[j, None] > TOUCH_CLOSING_M)
        # Nothing moves while the hand glides (a cube still carried onto a stack is no locate).
        glides = passes & (travel[:, None] >= LOCATE_TRAVEL_M) & closed_end[j, None]
        still = np.all(rests, axis=1, keepdims=True)
        ev["locate"][rows] = rests & still & (glides | touches | begun)
    return ev


def _object_motion(
    obj: FloatArray, i: int, j: NDArray[np.int64]
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """How each object moved from sample ``i`` to each of ``j`` (m,): the farthest it went
    horizontally, how far it rose, how much higher it ends and how far it came down from
    its highest to its end [m], each (m, K)."""
    seg = obj[i : int(j.max()) + 1]  # (n, K, 3)
    path_xy = np.maximum.accumulate(np.linalg.norm(seg[:, :, :2] - seg[0, :, :2], axis=-1), 0)
    highest = np.maximum.accumulate(seg[:, :, 2], axis=0)[j - i]
    return (
        path_xy[j - i],
        highest - seg[0, :, 2],
        obj[j, :, 2] - seg[0, :, 2],
        highest - obj[j, :, 2],
    )


def _counts_before(mask: NDArray[np.bool_]) -> NDArray[np.int64]:
    """``out[t]``: how many samples before t hold ``mask`` (T, K): (T + 1, K)."""
    return np.concatenate([np.zeros((1, *mask.shape[1:]), dtype=np.int64), np.cumsum(mask, 0)])


def _closed_lately(aperture: FloatArray, dt: float) -> NDArray[np.bool_]:
    """Per sample: the fingers closed (under :data:`CLOSED_M`) at some moment of the last
    :data:`CLOSED_END_S` up to it. Unknown (fingertips not seen) counts as closed: nothing
    says otherwise."""
    w = max(1, int(round(CLOSED_END_S / dt)))
    shut = ~(np.nan_to_num(aperture, nan=0.0) >= CLOSED_M)
    before = _counts_before(shut)
    return before[1:] - before[np.maximum(np.arange(1, shut.size + 1) - w, 0)] > 0


def _on_another_object(obj: FloatArray) -> NDArray[np.bool_]:
    """Per sample and object: it sits on another one (within 4.5 cm horizontally, more than
    3 cm above it). ``obj`` (T, K, 3) -> (T, K)."""
    K = obj.shape[1]
    out = np.zeros(obj.shape[:2], dtype=bool)
    for k in range(K):
        for m in range(K):
            if m != k:
                near = np.linalg.norm(obj[:, k, :2] - obj[:, m, :2], axis=-1) < 0.045
                out[:, k] |= near & (obj[:, k, 2] - obj[:, m, 2] > 0.03)
    return out


def _runs_with_widest(
    at: NDArray[np.bool_], aperture: FloatArray
) -> tuple[NDArray[np.int64], FloatArray]:
    """Per sample and object where ``at`` holds: the first sample of its run of ``at``, and
    the widest aperture (NaN ignored) from there to this sample. ``at`` (T, K)."""
    since = np.zeros(at.shape, dtype=np.int64)
    widest = np.full(at.shape, np.nan)
    for k in range(at.shape[1]):
        d = np.diff(np.concatenate([[0], at[:, k].astype(np.int8), [0]]))
        for a, b in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True):
            since[a:b, k] = a
            widest[a:b, k] = np.fmax.accumulate(aperture[a:b])
    return since, widest


#: The segmentation features a hand alone gives (the others need an object).
HAND_FEATURES = frozenset({"hand_speed", "fingertip_distance", "tcp_rise_fall"})
#: Skills a hand alone cannot show (stack onto what? push what?).
NEEDS_OBJECTS = frozenset({"stack", "push"})


def hand_evidence(
    demo: Demonstration,
    idx: NDArray[np.int64],
    pairs: NDArray[np.int64],
    active: NDArray[np.bool_],
    open_end: bool = False,
) -> dict[str, NDArray[np.bool_]]:
    """What a hand alone says about each segment: ``{skill: (P, 1) bool}``.

    Without objects, holding can only be read from the fingers: pick_up ends with
    fingers that closed in its second half; move_with keeps them closed; place opens
    them and ends open; locate keeps them closed through its second half.
    (:data:`NEEDS_OBJECTS` are not segments of a hand alone.) ``open_end``: as in
    :func:`physical_evidence`; an approach that ends with the demonstration may have only
    begun, and the fingers, which may still close or open, rule none out.
    """
    P = len(pairs)
    closed = demo.grip_closed
    ev = {s: np.zeros((P, 1), dtype=bool) for s in ("pick_up", "move_with", "place", "locate")}
    for p in np.flatnonzero(active):
        i, j = idx[pairs[p, 0]], idx[pairs[p, 1]]
        c = closed[i : j + 1]
        half = c[c.size // 2 :]
        closes_late = bool(c[-1]) and not bool(half.all())
        begun = open_end and pairs[p, 1] == idx.size - 1
        ev["pick_up"][p] = closes_late or begun
        ev["move_with"][p] = float(np.mean(c)) >= 0.8
        ev["place"][p] = ((not bool(c[-1])) and bool(c.any())) or begun
        ev["locate"][p] = bool(half.all()) or begun
    return ev
