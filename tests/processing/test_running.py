"""The running filters give scipy.ndimage's numbers to the bit."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.ndimage import maximum_filter1d, median_filter, uniform_filter1d

from handlfd.processing.running import running_max, running_mean, running_median


def _same_bits(a: np.ndarray, b: np.ndarray) -> None:
    assert a.shape == b.shape
    np.testing.assert_array_equal(a.view(np.uint64), b.view(np.uint64))


@pytest.mark.parametrize("seed", range(4))
def test_running_max_and_mean_are_scipys(seed: int) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(200):
        n, size = int(rng.integers(1, 300)), int(rng.integers(1, 40))  # windows past both ends
        x = np.abs(rng.normal(0.0, 1.0, n)) * 10.0 ** float(rng.integers(-4, 3))
        if rng.random() < 0.5:
            x = np.cumsum(x)  # a speed-like trend: the running sum's rounding shows
        _same_bits(running_max(x, size), maximum_filter1d(x, size))
        _same_bits(running_mean(x, size), uniform_filter1d(x, size))


@pytest.mark.parametrize("seed", range(3))
def test_running_median_is_scipys(seed: int) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(40):
        n, c, half = int(rng.integers(1, 250)), int(rng.integers(1, 64)), int(rng.integers(1, 20))
        x = rng.normal(0.0, 0.05, (n, c))
        if rng.random() < 0.5:
            x = np.abs(np.round(x, 2)) + 0.5  # ties (no signed zeros, which the two order apart)
        expected = median_filter(x, size=(2 * half + 1, 1), mode="nearest")
        _same_bits(running_median(x, half), expected)
