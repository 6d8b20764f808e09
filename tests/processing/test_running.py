"""The running filters give scipy.ndimage's numbers to the bit; the median and quantiles
numpy's."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.ndimage import maximum_filter1d, median_filter, uniform_filter1d

from handlfd.processing.running import (
    median,
    percentile,
    quantile,
    running_max,
    running_mean,
    running_median,
)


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


@pytest.mark.parametrize("seed", range(3))
def test_median_and_quantiles_are_numpys(seed: int) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(150):
        shape = (int(rng.integers(1, 40)),) + (
            (int(rng.integers(1, 4)),) if rng.random() < 0.4 else ()
        )
        x = rng.normal(0.0, 1.0, shape) * 10.0 ** float(rng.integers(-4, 3))
        if rng.random() < 0.2:
            x[tuple(int(rng.integers(0, k)) for k in shape)] = np.nan
        for axis in (None, 0):
            a, b = np.median(x, axis=axis), median(x, axis=axis)
            assert type(a) is type(b)
            _same_bits(np.atleast_1d(a), np.atleast_1d(b))
        flat = x.ravel()
        for q in (0, 1, 10, 33.3, 50, 90, 99, 100):
            _same_bits(np.atleast_1d(np.percentile(flat, q)), np.atleast_1d(percentile(flat, q)))
        _same_bits(np.percentile(flat, [1, 99]), percentile(flat, [1, 99]))
        _same_bits(np.atleast_1d(np.quantile(flat, 0.05)), np.atleast_1d(quantile(flat, 0.05)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert np.isnan(np.median(np.zeros(0))) and np.isnan(median(np.zeros(0)))
