"""Whole-array forms against the per-sample loops they replaced (kept here as references)."""

from __future__ import annotations

import numpy as np
import pytest

from handlfd.mapping import grip_state
from handlfd.processing.hand_shape import kabsch, smooth_shape
from handlfd.processing.smoothing import _grow_runs, whittaker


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


def _smooth_shape_one_by_one(t, local, grid, cutoff_hz, smoothing):  # type: ignore[no-untyped-def]
    out = np.full((grid.size, 21, 3), np.nan)
    for k in range(21):
        obs = np.all(np.isfinite(local[:, k]), axis=1)
        if obs.sum() >= 3:
            out[:, k] = whittaker(t[obs], local[obs, k], grid, cutoff_hz, **smoothing).z
    return out


def test_keypoints_seen_alike_fitted_together_give_the_same_bits() -> None:
    rng = np.random.default_rng(4)
    t = np.sort(rng.uniform(0.0, 20.0, 400))
    grid = np.arange(0.0, 20.0, 1 / 30)
    local = np.cumsum(rng.normal(0.0, 0.002, (t.size, 21, 3)), axis=0)
    local[rng.random(t.size) < 0.1, :8] = np.nan  # keypoints 0-7 unseen together
    local[rng.random((t.size, 21)) < 0.05] = np.nan  # and each on its own
    local[:, 9] = local[:, 10] = local[:, 11]  # three seen alike throughout
    local[:, 12] = np.nan  # one never seen
    weights = rng.uniform(0.3, 3.0, grid.size)
    smoothing = {"robust": False, "order": 3, "penalty_weights": weights}
    grouped = smooth_shape(t, local, grid, 2.0, smoothing)
    expected = _smooth_shape_one_by_one(t, local, grid, 2.0, smoothing)
    np.testing.assert_array_equal(grouped.view(np.uint64), expected.view(np.uint64))


def test_a_samples_kabsch_fit_does_not_depend_on_the_others() -> None:
    # palm_frames keeps the rows of its last fit instead of fitting a subset again.
    rng = np.random.default_rng(5)
    template = rng.normal(0.0, 0.03, (6, 3))
    points = template[None] + rng.normal(0.0, 0.003, (500, 6, 3))
    w = (rng.random((500, 6)) > 0.2).astype(float)
    w[:, :3] = 1.0
    R, o = kabsch(template, points, w)
    rows = np.flatnonzero(rng.random(500) < 0.6)
    R_sub, o_sub = kabsch(template, points[rows], w[rows])
    np.testing.assert_array_equal(R_sub.view(np.uint64), R[rows].view(np.uint64))
    np.testing.assert_array_equal(o_sub.view(np.uint64), o[rows].view(np.uint64))
