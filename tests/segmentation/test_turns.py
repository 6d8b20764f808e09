"""The raw TCP height's turns: where a climb starts and stops, sample by sample."""

from __future__ import annotations

import numpy as np

from handlfd.recording.format import TCP_KEYPOINTS
from handlfd.segmentation.turns import TurnWatch

RATE_HZ = 30.0


def _min_jerk(s: np.ndarray) -> np.ndarray:
    s = np.clip(s, 0.0, 1.0)
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def _heights(t: np.ndarray) -> np.ndarray:
    """Still for 1 s, a 15 cm climb over 1 s, still for 1 s, back down over 1 s."""
    return 0.15 * (_min_jerk(t - 1.0) - _min_jerk(t - 3.0))


def _keypoints(h: float, up: np.ndarray) -> np.ndarray:
    kp = np.zeros((21, 3))
    kp[TCP_KEYPOINTS] = np.array([0.3, 0.1, 0.5]) + h * up
    return kp


def _watch(heights: np.ndarray, t: np.ndarray, up: np.ndarray, T: np.ndarray) -> TurnWatch:
    watch = TurnWatch()
    watch.frame(T)
    for ti, h in zip(t, heights, strict=True):
        watch.add(float(ti), _keypoints(float(h), up))
    return watch


def test_a_climb_turns_once_it_has_lifted_and_once_it_stops() -> None:
    t = np.arange(0.0, 4.5, 1.0 / RATE_HZ)
    # The camera looks down at the table from an angle: up is not its y axis.
    c, s = np.cos(2.2), np.sin(2.2)
    R = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    T = np.eye(4)
    T[:3, :3] = R
    up = R[2]  # the reference frame's z axis in camera coordinates
    watch = _watch(_heights(t), t, up, T)
    # The descent is no climb: no turn until the hand climbs again.
    assert len(watch.turns) == 2, watch.turns
    start, stop = watch.turns
    # 1.5 cm of a 15 cm min-jerk climb: 0.27 s after it starts (plus the median's sample).
    assert 1.2 < start < 1.4
    # The climb ends at 2.0 s: no new height for 0.2 s.
    assert 2.15 < stop < 2.3


def test_noise_and_one_wild_sample_are_no_turn() -> None:
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 3.0, 1.0 / RATE_HZ)
    heights = 0.002 * rng.standard_normal(t.size)
    heights[40] = 0.08  # one keypoint estimate far off
    watch = _watch(heights, t, np.array([0.0, 0.0, 1.0]), np.eye(4))
    assert watch.turns == []


def test_no_turn_before_the_frame_is_known_nor_without_the_tcp() -> None:
    watch = TurnWatch()
    t = np.arange(0.0, 3.0, 1.0 / RATE_HZ)
    for ti, h in zip(t, _heights(t + 0.5), strict=True):
        assert not watch.add(float(ti), _keypoints(float(h), np.array([0.0, 0.0, 1.0])))
    watch.frame(np.eye(4))
    lost = np.full((21, 3), np.nan)
    assert not any(watch.add(float(ti), lost) for ti in t)
    assert watch.turns == []


def test_a_new_frame_starts_afresh() -> None:
    """Heights along another up direction do not compare with the old ones: the jump
    between them is no turn."""
    watch = TurnWatch()
    tilted = np.eye(4)
    tilted[:3, :3] = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    watch.frame(tilted)  # up is the camera's y axis: the TCP is 0.1 m high
    t = np.arange(0.0, 1.0, 1.0 / RATE_HZ)
    for ti in t:
        watch.add(float(ti), _keypoints(0.0, np.array([0.0, 0.0, 1.0])))
    watch.frame(np.eye(4))  # up is the camera's z axis: the same TCP is 0.5 m high
    for ti in t + 1.0:
        watch.add(float(ti), _keypoints(0.0, np.array([0.0, 0.0, 1.0])))
    assert watch.turns == []


def test_a_frame_estimated_anew_at_every_update_keeps_the_climb() -> None:
    """Each update estimates the reference frame anew, its up direction a few tenths of a
    degree off the last (harsh noise). Started afresh at each, the watch lost every climb
    under way; it still sees the climb start and stop with a new frame every 0.3 s."""
    t = np.arange(0.0, 4.5, 1.0 / RATE_HZ)
    rng = np.random.default_rng(5)
    watch = TurnWatch()
    for i, (ti, h) in enumerate(zip(t, _heights(t), strict=True)):
        if i % 9 == 0:  # an update: the frame tilted 0.3 degrees about a random axis
            axis = rng.normal(size=3)
            axis /= np.linalg.norm(axis)
            a = np.radians(0.3)
            K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
            T = np.eye(4)
            T[:3, :3] = np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * K @ K
            watch.frame(T)
        watch.add(float(ti), _keypoints(float(h), np.array([0.0, 0.0, 1.0])))
    assert len(watch.turns) == 2, watch.turns
    start, stop = watch.turns
    assert 1.2 < start < 1.4
    assert 2.15 < stop < 2.3


def test_a_climb_under_harsh_noise_turns_as_often_as_a_clean_one() -> None:
    """9 mm of noise on the raw TCP height (harsh noise): a fixed 1 cm drop ended climbs
    that went on and a 1.5 cm lift started ones that never came, each turn an update or
    three that found nothing. The distances grow with the noise the watch measures; the
    climb still turns where it starts and stops, within a few samples."""
    t = np.arange(0.0, 4.5, 1.0 / RATE_HZ)
    up = np.array([0.0, 0.0, 1.0])
    starts, stops, counts = [], [], []
    for seed in range(10):
        noise = 0.009 * np.random.default_rng(seed).standard_normal(t.size)
        watch = _watch(_heights(t) + noise, t, up, np.eye(4))
        counts.append(len(watch.turns))
        if len(watch.turns) == 2:
            starts.append(watch.turns[0])
            stops.append(watch.turns[1])
    assert sum(c == 2 for c in counts) >= 8, counts
    assert max(counts) <= 4, counts
    assert 1.2 < np.median(starts) < 1.5
    assert 2.1 < np.median(stops) < 2.5
