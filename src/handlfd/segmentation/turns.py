"""Where the hand's climb starts or stops, seen sample by sample: when an update may cut.

Every cut between skills lies at a rise's start or end (the grammar alternates approaches
and rises), and the online segmenter sees a cut once the TCP has climbed so far after it
(a rise under way) or has stopped climbing (the approach after a rise). :class:`TurnWatch`
follows the raw TCP height (the mean of the TCP's keypoints, along the table's up
direction) causally, at no cost worth counting, and says when it turned: it climbed
``lift_m`` above its lowest point since the last turn, or, while climbing, fell ``drop_m``
below its highest or made no new height for ``still_s``. Its height is the median of the
last :data:`MEDIAN_OF` samples, so that one wild keypoint is no turn. Under more noise
than the default distances allow for, they grow with it: the height's noise is estimated
from the last :data:`NOISE_OF` samples (their second differences), and a climb must
start :data:`LIFT_SIGMAS` of it above the lowest, stop :data:`DROP_SIGMAS` below the
highest (harsh noise, 9-11 mm on a raw TCP height: 2.5 times as many turns as cuts,
each an update or three that found nothing; 1.3-1.5 times with the distances grown).

It only says when to look: the segmenter's cuts are the segmenter's, from the processed
window; a turn that is noise costs one update that finds nothing.

The up direction is each update's estimate of the reference frame, a little different
every time (harsh noise: by 0.1-0.3 degrees). The watch keeps the TCP's points, not their
heights, and measures them along the newest up direction; only one more than
:data:`NEW_FRAME_DEG` off starts it afresh. (Started afresh at every update, it lost each
climb under way: harsh 10 Hz scenario 1 seed 301 saw no turn in its first 6 s, and a
move_with was emitted 2.1 s after it ended, at the clock's next tick.)
"""

from __future__ import annotations

from collections import deque

import numpy as np
from numpy.typing import NDArray

from handlfd.recording import format as fmt

FloatArray = NDArray[np.float64]

#: The watched height is the median of this many samples' heights.
MEDIAN_OF = 3
#: An up direction this far [deg] from the last one is another frame: the watch starts
#: afresh (heights along it do not compare with the old ones).
NEW_FRAME_DEG = 5.0
#: The height's noise is estimated from the last NOISE_OF samples' raw heights, kept
#: from the first sample on (before the frame is known: heights along the newest up
#: direction); the watch sees no turn before it has NOISE_MIN of them.
NOISE_OF, NOISE_MIN = 60, 9
#: A climb starts this many times the watched height's noise above its lowest point, and
#: stops this many below its highest, if that is more than ``lift_m`` and ``drop_m``.
LIFT_SIGMAS, DROP_SIGMAS = 4.5, 3.0
#: The noise of a median of three samples, as a share of one sample's (normal noise).
_MEDIAN_OF_3 = 0.67


class TurnWatch:
    """The raw TCP height's turns (a climb starting or stopping), fed each hand sample.

    Parameters
    ----------
    lift_m : float
        A climb has started once the height is this much [m] above its lowest since the
        last turn.
    drop_m : float
        A climb has stopped once the height is this much [m] below its highest since the
        last turn,
    still_s : float
        or once it made no new height for this long [s].
    """

    def __init__(self, lift_m: float = 0.015, drop_m: float = 0.01, still_s: float = 0.2) -> None:
        self.lift_m, self.drop_m, self.still_s = lift_m, drop_m, still_s
        self._up: FloatArray | None = None  # the reference frame's z axis in the camera frame
        self._recent: deque[FloatArray] = deque(maxlen=MEDIAN_OF)  # TCP points, camera frame
        self._noisy: deque[FloatArray] = deque(maxlen=NOISE_OF)  # the same, for the noise
        self._climbing = False
        # Where the height was lowest (highest while climbing) since the turn, and when.
        self._extreme: FloatArray | None = None
        self._extreme_t = np.nan
        self.turns: list[float] = []  # the times [s] of the turns so far

    def frame(self, T_ref_cam: FloatArray) -> None:
        """The reference frame (the camera's pose in it): heights are along its z axis.
        One whose up direction is more than :data:`NEW_FRAME_DEG` off the last starts the
        watch afresh (heights along it do not compare with the old ones)."""
        up = np.asarray(T_ref_cam, dtype=np.float64)[2, :3]
        up = up / np.linalg.norm(up)
        turned = self._up is None or float(up @ self._up) < np.cos(np.radians(NEW_FRAME_DEG))
        self._up = up
        if turned:
            self._recent.clear()
            self._extreme = None

    def add(self, t: float, keypoints: FloatArray) -> bool:
        """One hand sample ((21, 3) keypoints in the camera frame, NaN where not
        estimated); whether the height turned with it."""
        tcp = keypoints[fmt.TCP_KEYPOINTS]
        if not np.isfinite(tcp).all():
            return False
        self._noisy.append(tcp.mean(axis=0))
        if self._up is None or len(self._noisy) < NOISE_MIN:
            return False
        self._recent.append(self._noisy[-1])
        heights = [float(self._up @ p) for p in self._recent]
        i = int(np.argsort(heights)[(len(heights) - 1) // 2])  # the median's (lower) point
        h, p = heights[i], self._recent[i]
        if self._extreme is None:
            self._extreme, self._extreme_t = p, t
            return False
        extreme = float(self._up @ self._extreme)
        if self._climbing:
            if h > extreme:
                self._extreme, self._extreme_t = p, t
                return False
            drop = max(self.drop_m, DROP_SIGMAS * self._noise())
            turned = h <= extreme - drop or t - self._extreme_t >= self.still_s
        else:
            if h < extreme:
                self._extreme, self._extreme_t = p, t
                return False
            turned = h >= extreme + max(self.lift_m, LIFT_SIGMAS * self._noise())
        if turned:
            self._climbing = not self._climbing
            self._extreme, self._extreme_t = p, t
            self.turns.append(t)
        return turned

    def _noise(self) -> float:
        """The watched height's noise [m]: from the median absolute second difference of
        the last raw heights, which the hand's own motion barely moves from one sample to
        the next."""
        assert self._up is not None
        h = np.asarray(self._noisy) @ self._up
        second = h[1:-1] - 0.5 * (h[:-2] + h[2:])  # white noise: variance 1.5 sigma^2
        return float(1.4826 * np.median(np.abs(second)) / np.sqrt(1.5) * _MEDIAN_OF_3)
