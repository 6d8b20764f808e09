"""Local maxima of a sampled signal by distance and prominence, without scipy.signal.

The same peaks as ``scipy.signal.find_peaks(x, distance=D, prominence=P)``, step by
step as scipy takes them (its plateau midpoints, its priority order by height, its
bases), so the candidate cuts do not change; importing scipy.signal took a second of
every ``handlfd segment``. ``tests/test_peaks.py`` holds the two side by side.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

IntArray = NDArray[np.intp]


def local_maxima(x: NDArray[np.float64]) -> IntArray:
    """Indices of the local maxima of ``x`` (no NaN); a flat top counts once, at its middle."""
    peaks: list[int] = []
    values = x.tolist()
    i, i_max = 1, len(values) - 1
    while i < i_max:
        if values[i - 1] < values[i]:
            ahead = i + 1
            while ahead < i_max and values[ahead] == values[i]:
                ahead += 1
            if values[ahead] < values[i]:
                peaks.append((i + ahead - 1) // 2)
                i = ahead
        i += 1
    return np.asarray(peaks, dtype=np.intp)


def select_by_distance(peaks: IntArray, heights: NDArray[np.float64], distance: float) -> IntArray:
    """The peaks left when, highest first, each removes its neighbours closer than
    ``distance`` samples."""
    keep = np.ones(peaks.size, dtype=bool)
    gap = math.ceil(distance)
    order = np.argsort(heights)  # scipy's order, ties included
    for j in order[::-1].tolist():
        if not keep[j]:
            continue
        k = j - 1
        while k >= 0 and peaks[j] - peaks[k] < gap:
            keep[k] = False
            k -= 1
        k = j + 1
        while k < peaks.size and peaks[k] - peaks[j] < gap:
            keep[k] = False
            k += 1
    return peaks[keep]


def prominences(x: NDArray[np.float64], peaks: IntArray) -> NDArray[np.float64]:
    """Each peak's height above the higher of its two bases: the lowest points between
    it and the nearest higher sample (or the end) on either side."""
    out = np.empty(peaks.size, dtype=np.float64)
    for n, peak in enumerate(peaks.tolist()):
        top = x[peak]
        higher = np.flatnonzero(x[:peak] > top)
        left = x[(higher[-1] + 1 if higher.size else 0) : peak + 1].min()
        higher = np.flatnonzero(x[peak:] > top)
        right = x[peak : (peak + higher[0] if higher.size else x.size)].min()
        out[n] = top - max(left, right)
    return out


def find_peaks(x: NDArray[np.float64], *, prominence: float, distance: float) -> IntArray:
    """The peaks of ``x`` at least ``distance`` samples apart (the higher one kept) with
    at least ``prominence``: ``scipy.signal.find_peaks(x, distance=, prominence=)[0]``."""
    if distance < 1:
        raise ValueError("distance must be at least 1 sample")
    x = np.ascontiguousarray(x, dtype=np.float64)
    peaks = local_maxima(x)
    peaks = select_by_distance(peaks, x[peaks], distance)
    return peaks[prominences(x, peaks) >= prominence]
