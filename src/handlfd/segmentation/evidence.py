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


def physical_evidence(
    demo: Demonstration, idx: NDArray[np.int64], pairs: NDArray[np.int64], active: NDArray[np.bool_]
) -> dict[str, NDArray[np.bool_]]:
    """Per segment and object: is the skill physically possible? ``{skill: (P, K) bool}``.

    pick_up: the object rests, the TCP ends at it and the fingers close; move_with: the
    object rises;
    place / stack: the object comes down (from its highest in the segment), onto the table
    or onto another object;
    move_to: nothing rises with the hand; push: the object slides without being
    lifted or set down; locate: every object rests and the TCP passes over this one,
    travelling 6 cm or more, or ends centred on it below its top, the fingers closing (a
    touch: nothing lifted).
    """
    P, K = len(pairs), demo.object_ids.size
    dt = float(demo.t[1] - demo.t[0])
    obj = np.nan_to_num(demo.p_ref_obj)
    prox = np.nan_to_num(demo.proximity, nan=np.inf)
    rel = np.nan_to_num(demo.tcp_in_obj, nan=np.inf)
    ev = {
        s: np.zeros((P, K), dtype=bool)
        for s in ("pick_up", "move_with", "place", "stack", "move_to", "push", "locate")
    }
    for p in np.flatnonzero(active):
        i, j = idx[pairs[p, 0]], idx[pairs[p, 1]]
        seg = obj[i : j + 1]  # (n, K, 3)
        path_xy = np.max(np.linalg.norm(seg[:, :, :2] - seg[0, :, :2], axis=-1), axis=0)
        lift = np.max(seg[:, :, 2], axis=0) - seg[0, :, 2]
        gain = seg[-1, :, 2] - seg[0, :, 2]
        descent = np.max(seg[:, :, 2], axis=0) - seg[-1, :, 2]  # from its highest to its end
        rests = (path_xy < 0.03) & (lift < 0.02)
        horizontal = np.linalg.norm(rel[i : j + 1, :, :2], axis=-1)
        above = rel[i : j + 1, :, 2]
        # Gliding over it: low above its top for a while (a transport passing high over
        # a cube is no locate).
        over = (horizontal < 0.04) & (above > 0.005) & (above < 0.07)
        passes = (over.sum(axis=0) * dt >= 0.2) & np.any(horizontal < 0.025, axis=0)
        end = obj[j]
        on_other = np.zeros(K, dtype=bool)
        for k in range(K):
            for m in range(K):
                if (
                    m != k
                    and np.linalg.norm(end[k, :2] - end[m, :2]) < 0.045
                    and end[k, 2] - end[m, 2] > 0.03
                ):
                    on_other[k] = True
        # ... and the fingers close on it (a hand that only hovers there grasps nothing).
        aperture = demo.aperture[i : j + 1]
        closes = j > i and bool(np.nanmax(aperture) - aperture[-1] > TOUCH_CLOSING_M)
        ev["pick_up"][p] = rests & (prox[j] < 0.08) & closes
        ev["move_with"][p] = gain > 0.02
        ev["place"][p] = (descent > 0.015) & ~on_other
        ev["stack"][p] = (descent > 0.005) & on_other
        ev["move_to"][p] = np.all(lift < 0.02)
        ev["push"][p] = (path_xy > 0.025) & (lift < PUSH_MAX_LIFT_M) & (descent < PUSH_MAX_LIFT_M)
        # ... and a glide travels: it passes over the object from one side to the other.
        tcp_xy = np.nan_to_num(demo.p_ref_tcp[i : j + 1, :2])
        travel = float(np.linalg.norm(tcp_xy[-1] - tcp_xy[0])) if j > i else 0.0
        # ... or it reaches the object and closes the fingers on it without lifting it (a
        # touch, or a grasp that did not hold): it ends centred on the object below its
        # top, and the fingers close while it is there (a push closes them on the way).
        at = (horizontal < TOUCH_RADIUS_M) & (above < 0.01) & (above > -0.08)  # (n, K)
        touches = _closes_while(demo.aperture[i : j + 1], at)
        # Nothing moves while the hand glides (a cube still carried onto a stack is no locate).
        ev["locate"][p] = (
            rests & ((passes & (travel >= LOCATE_TRAVEL_M)) | touches) & bool(np.all(rests))
        )
    return ev


#: The segmentation features a hand alone gives (the others need an object).
HAND_FEATURES = frozenset({"hand_speed", "fingertip_distance", "tcp_rise_fall"})
#: Skills a hand alone cannot show (stack onto what? push what?).
NEEDS_OBJECTS = frozenset({"stack", "push"})


def hand_evidence(
    demo: Demonstration, idx: NDArray[np.int64], pairs: NDArray[np.int64], active: NDArray[np.bool_]
) -> dict[str, NDArray[np.bool_]]:
    """What a hand alone says about each segment: ``{skill: (P, 1) bool}``.

    Without objects, holding can only be read from the fingers: pick_up ends with
    fingers that closed in its second half; move_with keeps them closed; place opens
    them and ends open; locate keeps them closed through its second half.
    (:data:`NEEDS_OBJECTS` are not segments of a hand alone.)
    """
    P = len(pairs)
    closed = demo.grip_closed
    ev = {s: np.zeros((P, 1), dtype=bool) for s in ("pick_up", "move_with", "place", "locate")}
    for p in np.flatnonzero(active):
        i, j = idx[pairs[p, 0]], idx[pairs[p, 1]]
        c = closed[i : j + 1]
        half = c[c.size // 2 :]
        closes_late = bool(c[-1]) and not bool(half.all())
        ev["pick_up"][p] = closes_late
        ev["move_with"][p] = float(np.mean(c)) >= 0.8
        ev["place"][p] = (not bool(c[-1])) and bool(c.any())
        ev["locate"][p] = bool(half.all())
    return ev


def _closes_while(aperture: FloatArray, at: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """Per object: ``at`` holds at the end and, over that last run of it, the aperture
    falls by more than :data:`TOUCH_CLOSING_M` to the end. ``aperture`` (n,), ``at`` (n, K)."""
    out = np.zeros(at.shape[1], dtype=bool)
    for k in np.flatnonzero(at[-1]):
        away = np.flatnonzero(~at[:, k])
        first = int(away[-1]) + 1 if away.size else 0
        run = aperture[first:]
        out[k] = bool(np.nanmax(run) - run[-1] > TOUCH_CLOSING_M) if run.size > 1 else False
    return out
