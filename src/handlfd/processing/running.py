"""Running maximum, mean and median over a window of samples, in numpy.

The same numbers as ``scipy.ndimage``'s ``maximum_filter1d`` and ``uniform_filter1d``
(their default mode, ``reflect``) and ``median_filter`` (mode ``nearest``, along axis 0
only), to the bit, for finite input; a test checks it. scipy.ndimage costs a
``handlfd process`` more to import than these cost to run.
"""

from __future__ import annotations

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
    windows = sliding_window_view(np.pad(x, ((half, half), (0, 0)), mode="edge"), 2 * half + 1, 0)
    return np.partition(windows, half, axis=-1)[..., half]
