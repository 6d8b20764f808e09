"""Alignment of streams in time (thesis 3.3): the nearest observation, within a gap limit.

The thesis paired every hand sample with the marker sample nearest in time.
A marker lost for two seconds would then contribute a two-second-old pose;
here an observation further away than ``max_gap_s`` is "missing", not stale.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def nearest_observation(
    t_query: FloatArray, t_obs: FloatArray, max_gap_s: float
) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """Index of the observation nearest in time to each query, and whether it is close enough.

    Parameters
    ----------
    t_query : ndarray, shape (n,)
        Times [s] to align to.
    t_obs : ndarray, shape (m,)
        Observation times [s], sorted; NaN entries are ignored.
    max_gap_s : float
        Observations further than this [s] count as missing.

    Returns
    -------
    index : ndarray, shape (n,)
        Index into ``t_obs`` (undefined where ``ok`` is False).
    ok : ndarray, shape (n,)
        True where the nearest observation is within ``max_gap_s``.
    """
    t_query = np.asarray(t_query, dtype=np.float64)
    t_obs = np.asarray(t_obs, dtype=np.float64)
    valid = np.flatnonzero(np.isfinite(t_obs))
    if valid.size == 0:
        return np.zeros(t_query.shape, dtype=np.int64), np.zeros(t_query.shape, dtype=bool)
    tv = t_obs[valid]
    right = np.clip(np.searchsorted(tv, t_query), 0, tv.size - 1)
    left = np.clip(right - 1, 0, tv.size - 1)
    use_left = np.abs(t_query - tv[left]) <= np.abs(tv[right] - t_query)
    nearest = np.where(use_left, left, right)
    ok = np.abs(tv[nearest] - t_query) <= max_gap_s
    return valid[nearest], ok


def gap_lengths(t_grid: FloatArray, t_obs: FloatArray) -> FloatArray:
    """For each grid time, the length [s] of the observation gap it lies in (0 at an observation).

    Before the first or after the last observation, the gap runs to the grid's end.
    """
    t_obs = np.sort(np.asarray(t_obs, dtype=np.float64)[np.isfinite(t_obs)])
    if t_obs.size == 0:
        return np.full(t_grid.shape, np.inf)
    edges = np.concatenate([[-np.inf], t_obs, [np.inf]])
    k = np.searchsorted(t_obs, t_grid)
    lo, hi = edges[k], edges[k + 1]
    lo = np.where(np.isinf(lo), t_grid[0], lo)
    hi = np.where(np.isinf(hi), t_grid[-1], hi)
    return hi - lo


def true_runs(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """Half-open index ranges [a, b) where ``mask`` is True."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()
    return list(zip(starts, ends, strict=True))
