"""Whole-array forms against the per-sample loops they replaced (kept here as references)."""

from __future__ import annotations

import numpy as np
import pytest

from handlfd.mapping import grip_state
from handlfd.processing.smoothing import _grow_runs


def _grow_runs_loop(seed: np.ndarray, candidate: np.ndarray, t: np.ndarray) -> np.ndarray:
    order = np.argsort(t, kind="stable")
    s, c = seed[order].copy(), candidate[order]
    for i in range(1, s.size):  # forward
        s[i] |= s[i - 1] and c[i]
    for i in range(s.size - 2, -1, -1):  # backward
        s[i] |= s[i + 1] and c[i]
    out = np.empty_like(s)
    out[order] = s
    return out


def _grip_state_loop(a: np.ndarray, hysteresis_m: float) -> np.ndarray:
    ok = np.isfinite(a)
    if not ok.any():
        return np.zeros(a.shape, dtype=bool)
    mean = float(np.mean(a[ok]))
    lo, hi = mean - hysteresis_m, mean + hysteresis_m
    state = np.zeros(a.shape, dtype=bool)
    closed = bool(a[ok][0] < mean)
    for i, v in enumerate(a):
        if np.isfinite(v):
            if closed and v > hi:
                closed = False
            elif not closed and v < lo:
                closed = True
        state[i] = closed
    return state


@pytest.mark.parametrize("seed", range(3))
def test_grow_runs_is_the_loop(seed: int) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(300):
        n = int(rng.integers(1, 120))
        t = np.round(rng.uniform(0.0, 5.0, n), 1)  # unsorted, with ties
        seeds = rng.random(n) < rng.uniform(0.0, 0.3)
        candidates = rng.random(n) < rng.uniform(0.0, 1.0)
        np.testing.assert_array_equal(
            _grow_runs(seeds, candidates, t), _grow_runs_loop(seeds, candidates, t)
        )


@pytest.mark.parametrize("seed", range(3))
def test_grip_state_is_the_loop(seed: int) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(300):
        n = int(rng.integers(1, 200))
        a = 0.06 + 0.02 * np.sin(np.linspace(0, rng.uniform(1, 20), n)) + rng.normal(0, 0.004, n)
        a[rng.random(n) < rng.uniform(0.0, 0.5)] = np.nan
        h = float(rng.choice([0.0, 0.002, 0.005, 0.02]))
        np.testing.assert_array_equal(grip_state(a, h), _grip_state_loop(a, h))
