"""The gap-aware robust smoother against known signals and against the DCT reference."""

from __future__ import annotations

import numpy as np
import pytest

from handlfd.errors import HandlfdError
from handlfd.processing.smoothing import butter_lowpass, penalty_for_cutoff, smoothn, whittaker

SIGNAL_ATOL = 1e-6


def test_banded_solver_equals_smoothn_dct_on_a_uniform_grid() -> None:
    rng = np.random.default_rng(0)
    t = np.arange(300) / 30.0
    y = np.sin(2 * np.pi * 0.7 * t) + rng.normal(0, 0.2, t.size)
    y[rng.random(t.size) < 0.2] = np.nan  # missing values: weight 0
    fit = whittaker(t, y, t, 2.0, robust=False, order=2)
    density = np.isfinite(y).sum() / t.size
    s = penalty_for_cutoff(2.0, 1 / 30.0) * density
    ref = smoothn(y, s, iterations=20000, tol=1e-13)
    np.testing.assert_allclose(fit.z, ref, atol=1e-5, rtol=0)


def test_recovers_a_known_signal_through_noise_gaps_and_outliers() -> None:
    rng = np.random.default_rng(1)
    t_obs = np.sort(rng.uniform(0, 10, 250))  # irregular stamps
    truth = lambda t: 0.1 * np.sin(2 * np.pi * 0.3 * t) + 0.02 * t  # noqa: E731
    y = truth(t_obs) + rng.normal(0, 0.003, t_obs.size)
    gap = (t_obs > 4.0) & (t_obs < 5.5)  # a 1.5 s gap
    y[gap] = np.nan
    outliers = rng.choice(np.flatnonzero(~gap), 8, replace=False)
    y[outliers] += 0.08
    grid = np.linspace(0, 10, 301)
    robust = whittaker(t_obs, y, grid, 1.5, robust=True, order=3, robust_scale_floor=0.002)
    plain = whittaker(t_obs, y, grid, 1.5, robust=False, order=3)
    inner = (grid > 0.5) & (grid < 9.5)
    err_robust = np.abs(robust.z - truth(grid))[inner]
    err_plain = np.abs(plain.z - truth(grid))[inner]
    assert err_robust.max() < 0.01  # through the gap too
    assert err_robust.max() < 0.5 * err_plain.max()  # outliers did harm the plain fit
    assert np.all(robust.weights[outliers] == 0)
    good = ~gap
    good[outliers] = False
    assert (robust.weights[good] > 0).mean() > 0.95  # good data is rarely rejected


def test_cutoff_means_the_same_for_sparse_and_dense_streams() -> None:
    """A sine well below the cut-off passes; one well above is removed, at 5 and at 30 Hz."""
    for rate in (5.0, 30.0):
        t = np.arange(0, 20, 1 / rate)
        grid = np.arange(0, 20, 1 / 30)
        low = np.sin(2 * np.pi * 0.2 * t)
        high = np.sin(2 * np.pi * 2.3 * t) if rate > 5 else np.zeros_like(t)
        z = whittaker(t, low + high, grid, 1.0, robust=False, order=3).z
        inner = (grid > 2) & (grid < 18)
        assert np.abs(z - np.sin(2 * np.pi * 0.2 * grid))[inner].max() < 0.05


def test_adaptive_penalty_weights_change_smoothing_locally() -> None:
    rng = np.random.default_rng(2)
    t = np.arange(0, 10, 1 / 30)
    y = rng.normal(0, 0.01, t.size)
    w = np.where(t < 5, 16.0, 1 / 16)
    z = whittaker(t, y, t, 2.0, robust=False, order=3, penalty_weights=w).z
    assert np.std(z[t < 4.5]) < 0.5 * np.std(z[t > 5.5])


def test_butterworth_guards() -> None:
    x = np.sin(np.linspace(0, 6, 100))
    assert butter_lowpass(x, 2.0, 30.0).shape == x.shape
    with pytest.raises(HandlfdError, match="too short"):
        butter_lowpass(x[:12], 2.0, 30.0)
    with pytest.raises(HandlfdError, match="missing values"):
        butter_lowpass(np.where(np.arange(100) == 5, np.nan, x), 2.0, 30.0)
    with pytest.raises(HandlfdError, match="half the sample rate"):
        butter_lowpass(x, 20.0, 30.0)
    with pytest.raises(HandlfdError, match="Nyquist"):
        penalty_for_cutoff(20.0, 1 / 30)
