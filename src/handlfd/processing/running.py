"""Running maximum, mean and median over a window of samples, in numpy; a median and
quantiles without the numpy module numpy's load.

The same numbers as ``scipy.ndimage``'s ``maximum_filter1d`` and ``uniform_filter1d``
(their default mode, ``reflect``) and ``median_filter`` (mode ``nearest``, along axis 0
only), to the bit, for finite input; a test checks it. scipy.ndimage costs a
``handlfd process`` more to import than these cost to run. :func:`median`,
:func:`quantile` and :func:`percentile` are numpy's to the bit, without the import of
``numpy.ma`` (17 ms of a command) numpy's make.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def _reflected(x: FloatArray, size: int) -> FloatArray:
    """``x`` (n,) extended by its mirror image (d c b a | a b c d | d c b a) for a window
    of ``size`` samples centred as scipy centres it (``size // 2`` before the sample)."""
    before = size // 2
    return np.pad(x, (before, size - before - 1), mode="symmetric")


def running_max(x: FloatArray, size: int) -> FloatArray:
    """The maximum of each window of ``size`` samples of ``x`` (n,): ``maximum_filter1d``."""
    return sliding_window_view(_reflected(np.asarray(x, dtype=np.float64), size), size).max(axis=1)


def running_mean(x: FloatArray, size: int) -> FloatArray:
    """The mean of each window of ``size`` samples of ``x`` (n,): ``uniform_filter1d``.

    As scipy computes it: one running sum, the first window summed in order, then each
    step adding the sample that enters less the one that leaves, divided by ``size``.
    """
    xp = _reflected(np.asarray(x, dtype=np.float64), size)
    first = np.add.accumulate(xp[:size])[-1:]
    steps = xp[size:] - xp[: xp.size - size]
    return np.add.accumulate(np.concatenate([first, steps])) / size


def running_median(x: FloatArray, half: int) -> FloatArray:
    """The median of each column of ``x`` (n, c) over the ``2 * half + 1`` samples around
    each row, the first and last row repeated beyond the ends: ``median_filter`` with
    ``size=(2 * half + 1, 1), mode="nearest"``. A column with a NaN gives NaN there."""
    x = np.asarray(x, dtype=np.float64)
    # Each column's samples contiguous (c, n + 2 half): the windows partitioned are runs
    # of memory, twice as fast as windows strided across the columns.
    padded = np.ascontiguousarray(np.pad(x, ((half, half), (0, 0)), mode="edge").T)
    windows = sliding_window_view(padded, 2 * half + 1, axis=1)
    return np.partition(windows, half, axis=-1)[..., half].T


def median(x: NDArray[np.floating] | NDArray[np.integer], axis: int | None = None) -> Any:
    """``np.median(x, axis)`` to the bit: the middle value, or the mean of the two middle
    ones, NaN where a NaN is among the values or there are none (without its warning)."""
    a = np.asarray(x)
    if axis is None:
        a, axis = a.ravel(), 0
    n = a.shape[axis]
    if n == 0:
        empty = np.full(a.shape[:axis] + a.shape[axis + 1 :], np.nan)
        return empty[()] if empty.ndim == 0 else empty
    lo, hi = (n - 1) // 2, n // 2
    part = np.partition(a, sorted({lo, hi}), axis=axis)
    out = (np.take(part, lo, axis=axis) + np.take(part, hi, axis=axis)) / 2.0
    if np.issubdtype(a.dtype, np.inexact):
        nan = np.isnan(a).any(axis=axis)
        out = np.where(nan, np.nan, out)
    return out[()] if np.ndim(out) == 0 else out


def quantile(x: NDArray[np.floating], q: float | FloatArray) -> Any:
    """``np.quantile(x, q)`` (its default, linear method) to the bit, for values ``x`` (any
    shape, taken flat) and quantiles ``q`` in [0, 1]; NaN where a NaN is among the values.
    (``np.quantile`` partitions at ``np.unique`` indices: an import of ``numpy.ma``.)"""
    s = np.sort(np.asarray(x, dtype=np.float64).ravel())
    n = s.size
    if n == 0:
        raise ValueError("no values to take a quantile of")
    virtual = np.asanyarray((n - 1) * np.asarray(q, dtype=np.float64))
    prev, nxt = np.atleast_1d(np.floor(virtual)), np.atleast_1d(np.floor(virtual) + 1)
    virtual = np.atleast_1d(virtual)
    above, below = virtual >= n - 1, virtual < 0
    prev[above], nxt[above] = -1, -1
    prev[below], nxt[below] = 0, 0
    i, j = prev.astype(np.intp), nxt.astype(np.intp)
    a, b, gamma = s[i], s[j], virtual - i
    diff = b - a
    out = np.add(a, diff * gamma)
    np.subtract(b, diff * (1 - gamma), out=out, where=gamma >= 0.5)
    if np.isnan(s[-1]):
        out = np.full_like(out, np.nan)
    return out[0] if np.ndim(q) == 0 else out


def percentile(x: NDArray[np.floating], q: float | FloatArray | list[float]) -> Any:
    """``np.percentile(x, q)`` to the bit (:func:`quantile` of ``q / 100``)."""
    return quantile(x, np.true_divide(q, 100))
