"""What the processing of an online window may still rewrite: where the cuts must wait.

A marker lost near the hand leaves a gap the processing fills from what follows it (the
object carried, pushed or left there), and a hand lost leaves nothing to cut by: the
cuts before such a stretch are final, the ones after it wait until it is seen again.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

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


def unsettled_from(demo: Demonstration, window: Recording) -> tuple[float, int | None, float]:
    """The earliest time [s] from which the processing may still rewrite the window (inf:
    none), what it waits for (a marker, -1: the hand; None: nothing but time) and when it
    is done, if it is only time ([s], inf: not known): the start of an object's last marker
    gap, still open or closed less than :data:`RESEEN_S` ago (done :data:`RESEEN_S` after
    it closed), if the hand came near it, below its top (a gap is filled from what follows
    it: carried, pushed or left), or the last sample of a hand lost since."""
    from handlfd.processing.align import true_runs

    t = demo.t
    horizon, cause, done = np.inf, None, np.inf
    usable = np.all(window.keypoint_observed[:, fmt.TCP_KEYPOINTS], axis=1)
    if usable.any():
        last_hand = float(window.hand_t[np.flatnonzero(usable)[-1]])
        if window.hand_t[-1] - last_hand > GAP_S:
            horizon, cause = last_hand, -1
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
        if np.any(near & low) and t[g0] < horizon:
            horizon, cause = float(t[g0]), int(demo.object_ids[k]) if not closed else None
            done = float(t[g1]) + RESEEN_S if closed else np.inf
    return horizon, cause, done
