"""The segmenter's peak finder gives scipy.signal.find_peaks' peaks, exactly."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import find_peaks as scipy_find_peaks

from handlfd.segmentation.peaks import find_peaks
from handlfd.synth import synthesize
from handlfd.workflow import process


def _signals() -> list[np.ndarray]:
    rng = np.random.default_rng(16)
    out = [np.zeros(0), np.zeros(1), np.zeros(5), np.array([0.0, 1.0, 0.0]), np.ones(50)]
    for n in (3, 10, 200, 1800):
        out.append(rng.normal(size=n))
        out.append(np.cumsum(rng.normal(size=n)) * 0.05)
        # Plateaus and ties: values on a coarse grid, runs of equal samples.
        out.append(np.repeat(rng.integers(0, 4, size=max(1, n // 3)), 3).astype(float) * 0.05)
        out.append(-np.round(np.abs(np.sin(np.linspace(0, 20, n))) + rng.normal(0, 0.01, n), 2))
    return out


@pytest.mark.parametrize("distance", [1, 2, 6, 6.5, 40])
@pytest.mark.parametrize("prominence", [0.0, 0.03, 0.2])
def test_same_peaks_as_scipy(distance, prominence):
    for x in _signals():
        want, _ = scipy_find_peaks(x, distance=distance, prominence=prominence)
        got = find_peaks(x, distance=distance, prominence=prominence)
        np.testing.assert_array_equal(got, want)
        assert got.dtype == want.dtype


def test_speed_minima_of_a_processed_recording():
    demo = process(synthesize("scenario4", seed=3, hand_rate_hz=30).recording).demonstration
    speed = np.nan_to_num(np.linalg.norm(demo.v_ref_tcp, axis=1))
    dt = float(demo.t[1] - demo.t[0])
    distance = max(1, int(0.2 / dt))
    want, _ = scipy_find_peaks(-speed, prominence=0.03, distance=distance)
    got = find_peaks(-speed, prominence=0.03, distance=distance)
    assert want.size > 5
    np.testing.assert_array_equal(got, want)


def test_distance_below_one_sample_is_refused():
    with pytest.raises(ValueError, match="at least 1"):
        find_peaks(np.zeros(4), prominence=0.0, distance=0.5)
