"""What the processing of an online window may still rewrite: where the cuts must wait.

A marker lost near the hand leaves a gap the processing fills from what follows it (the
object carried, pushed or left there), and a hand lost leaves nothing to cut by: the
cuts before such a stretch are final, the ones after it wait until it is seen again. An
object the fingers closed round and the hand lifted stays in the hand however it is seen
again: its gap holds the cuts only from where the hand lets it go (a cube hidden in the
hand from the grasp to the place: harsh 30 Hz seed 605 of the online benchmark emitted
its pick up and move_with at the recording's end, 4.2 and 3.4 s after they ended).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from handlfd.processing.object_lifts import PICKED_LIFT_M
from handlfd.processing.pipeline import Demonstration
from handlfd.recording import Recording
from handlfd.recording import format as fmt

#: The TCP this close [m] to where an unseen object was last seen, and lower than
#: BELOW_TOP_M above its marker (the top face), may move it (grasp or push it: the hand
#: holding a cube on top of it may not).
NEAR_UNSEEN_M = 0.12
BELOW_TOP_M = 0.01
#: An object's marker unseen this long [s] is a gap the processing fills from what follows.
GAP_S = 0.2
#: After a gap the processing reads this long [s] of the object seen again to fill it.
RESEEN_S = 0.5
#: An object carried off holds the cuts from where it comes down this much [m] from the
#: highest it was carried (to be set down: where it rests is read from its marker, and a
#: hand that sets it down may open its fingers unseen in the noise).
CARRIED_DOWN_M = 0.01


@dataclass
class Holdup:
    """What the cuts wait for: marker ``marker`` (-1: the hand) seen again, and for a
    marker :data:`RESEEN_S` of it (what the processing fills a gap from)."""

    marker: int
    since: float
    again: float | None = None  # when it was seen again [s]

    def seen(self, marker: int, t: float) -> None:
        if marker == self.marker and t > self.since and self.again is None:
            self.again = t

    def over(self, now: float) -> bool:
        wait = 0.0 if self.marker < 0 else RESEEN_S
        return self.again is not None and now >= self.again + wait


class Unsettled(NamedTuple):
    """What the processing of a window may still rewrite (:func:`unsettled_from`)."""

    horizon: float  # from here on [s] (inf: nothing)
    cause: int | None  # what it waits for: a marker, -1: the hand; None: nothing but time
    done: float  # when it is done, if it is only time [s] (inf: not known)
    lost: float  # where the gap it waits for starts [s] (the horizon, unless carried off)


def unsettled_from(demo: Demonstration, window: Recording) -> Unsettled:
    """The earliest time [s] from which the processing may still rewrite the window, what
    it waits for and when it is done: the start of an object's last marker gap, still open
    or closed less than :data:`RESEEN_S` ago (done :data:`RESEEN_S` after it closed), if
    the hand came near it, below its top (a gap is filled from what follows it: carried,
    pushed or left), or the last sample of a hand lost since. An open gap of an object the
    processing reads carried off holds only from where it is let go (:func:`_let_go`)."""
    from handlfd.processing.align import true_runs

    t = demo.t
    horizon, cause, done, lost = np.inf, None, np.inf, np.inf
    usable = np.all(window.keypoint_observed[:, fmt.TCP_KEYPOINTS], axis=1)
    if usable.any():
        last_hand = float(window.hand_t[np.flatnonzero(usable)[-1]])
        if window.hand_t[-1] - last_hand > GAP_S:
            horizon, cause, lost = last_hand, -1, last_hand
    for k in range(demo.object_ids.size):
        gaps = true_runs(~demo.obj_observed[:, k])
        if not gaps:
            continue
        g0, g1 = (int(g) for g in gaps[-1])
        closed = g1 < t.size
        if closed and (t[g1] < t[-1] - RESEEN_S or t[g1] - t[g0] < GAP_S):
            continue
        near = np.nan_to_num(demo.proximity[g0:g1, k], nan=np.inf) < NEAR_UNSEEN_M
        low = np.nan_to_num(demo.tcp_in_obj[g0:g1, k, 2], nan=np.inf) < BELOW_TOP_M
        if not np.any(near & low):
            continue
        horizon = min(horizon, float(t[g0]) if closed else _let_go(demo, k, g0))
        if t[g0] < lost:
            lost, cause = float(t[g0]), int(demo.object_ids[k]) if not closed else None
            done = float(t[g1]) + RESEEN_S if closed else np.inf
    return Unsettled(horizon, cause, done, lost)


def _let_go(demo: Demonstration, k: int, g0: int) -> float:
    """From when [s] the processing may still rewrite object ``k``'s gap from sample ``g0``
    to the window's end: its start, or, when the processing reads it carried off from
    there (carried by the hand where the gap starts, lifted :data:`PICKED_LIFT_M`: the
    fingers closed round it, or it was seen moving with the hand, as
    :func:`~handlfd.processing.object_gaps.fill_gap` reads a gap to the end), where it is
    no longer carried or comes down :data:`CARRIED_DOWN_M` (inf: neither yet). A pick up
    read inside the gap, from the fingers alone, does not count: harsh 15 Hz seed 1103 read
    the hand rising from a stack so, and the stack was emitted ending 1.2 s early."""
    carried = demo.obj_source[g0:, k] == 2
    off = np.flatnonzero(~carried)
    end = int(off[0]) if off.size else carried.size
    zs = demo.p_ref_obj[g0 : g0 + end, k, 2]
    if end == 0 or not np.nanmax(zs) - demo.p_ref_obj[max(g0 - 1, 0), k, 2] >= PICKED_LIFT_M:
        return float(demo.t[g0])
    down = np.flatnonzero(zs < np.fmax.accumulate(zs) - CARRIED_DOWN_M)
    end = int(down[0]) if down.size else end
    return float(demo.t[g0 + end]) if end < carried.size else np.inf
