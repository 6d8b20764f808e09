"""Motions that are no skill (thesis 5.2): a wave, a shake, a circle, a pause away.

A real demonstrator sometimes does something that none of the skills describes: waves at
someone, shakes the hand loose, draws a circle in the air while thinking, or takes the
hand away from the table for a moment. The synthesizer can insert such motions between
the skills of a sequence (``synthesize(..., foreign=("wave", "circle"))``) to check that
the segmenter marks them unknown instead of calling them a skill. Their truth segments
are labelled with the reserved skill name ``"unknown"`` and name what they are in
``"foreign"``.

Each motion starts where the hand is after a rise (nothing held) and ends where it started
(a pause away comes back), so that the skill after it is demonstrated as usual.
"""

from __future__ import annotations

import itertools

import numpy as np
from numpy.typing import NDArray

from handlfd.errors import HandlfdError
from handlfd.recording.labels import UNKNOWN_SKILL, Segment
from handlfd.synth.demonstrator import Demonstrator

FloatArray = NDArray[np.float64]

#: The kinds of foreign motion the synthesizer can insert.
FOREIGN_KINDS = ("wave", "shake", "circle", "pause")


def check_kinds(kinds: tuple[str, ...]) -> None:
    """Raise a :class:`HandlfdError` for a kind of foreign motion the synthesizer lacks."""
    bad = [k for k in kinds if k not in FOREIGN_KINDS]
    if bad:
        raise HandlfdError(
            f"unknown foreign motion {', '.join(map(repr, bad))}; the synthesizer inserts "
            f"{', '.join(FOREIGN_KINDS)}."
        )


def _oscillate(
    demo: Demonstrator, t0: float, half_periods: int, period: float, delta: FloatArray
) -> float:
    """Back-and-forth strokes of ``delta`` (half a period each), centred on the start."""
    t = t0
    demo.position.add(t, t + period / 4, delta / 2)
    t += period / 4
    for n in range(half_periods):
        demo.position.add(t, t + period / 2, -delta if n % 2 == 0 else delta)
        t += period / 2
    back = delta / 2 if half_periods % 2 == 1 else -delta / 2
    demo.position.add(t, t + period / 4, back)
    return t + period / 4


def _direction(rng: np.random.Generator, vertical: float = 0.0) -> FloatArray:
    angle = rng.uniform(-np.pi, np.pi)
    d = np.array([np.cos(angle), np.sin(angle), vertical])
    return d / np.linalg.norm(d)


def perform(demo: Demonstrator, kind: str) -> Segment:
    """Insert one foreign motion of ``kind`` at the demonstrator's clock; its segment."""
    rng = demo.rng
    start = max(demo.now, demo.xy_free_at)
    t0 = start + float(rng.uniform(0.1, 0.3))
    if kind == "wave":  # side to side, a hand's width, about 1.5 times a second
        period = float(rng.uniform(0.55, 0.8))
        delta = _direction(rng) * float(rng.uniform(0.10, 0.16))
        end = _oscillate(demo, t0, int(rng.integers(4, 7)), period, delta)
    elif kind == "shake":  # small and fast, in every direction
        period = float(rng.uniform(0.3, 0.4))
        delta = _direction(rng, float(rng.uniform(-0.5, 0.5))) * float(rng.uniform(0.04, 0.07))
        end = _oscillate(demo, t0, int(rng.integers(6, 10)), period, delta)
        R0, t = demo._R(), max(t0, demo.rotation.free_at())
        for n in range(int(rng.integers(4, 7))):  # the wrist twists with it
            demo.rotation.add(t, t + period / 2, R0 @ _roll(rng) if n % 2 == 0 else R0)
            t += period / 2
        demo.rotation.add(t, t + period / 2, R0)
        end = max(end, t + period / 2)
    elif kind == "circle":  # one or two circles in the air
        radius = float(rng.uniform(0.05, 0.09))
        rounds = int(rng.integers(1, 3))
        steps = 12 * rounds
        step_t = float(rng.uniform(1.6, 2.6)) / 12
        phase = rng.uniform(-np.pi, np.pi)
        sign = rng.choice([-1.0, 1.0])
        angles = phase + sign * np.linspace(0.0, 2 * np.pi * rounds, steps + 1)
        points = radius * np.stack([np.cos(angles), np.sin(angles), np.zeros(steps + 1)], axis=1)
        points -= points[0]
        t = t0
        for a, b in itertools.pairwise(points):
            demo.position.add(t, t + 1.6 * step_t, b - a)  # overlapping: a smooth circle
            t += step_t
        end = t + 0.6 * step_t
    elif kind == "pause":  # the hand taken away from the table, held, brought back
        away = _direction(rng, float(rng.uniform(0.2, 0.6))) * float(rng.uniform(0.18, 0.28))
        away[2] = min(away[2], 0.5 - float(demo._p()[2]))
        go = float(rng.uniform(0.8, 1.2))
        demo.position.add(t0, t0 + go, away)
        t1 = t0 + go + float(rng.uniform(2.0, 3.5))
        demo.position.add(t1, t1 + go, -away)
        end = t1 + go
    else:
        check_kinds((kind,))
        raise AssertionError(kind)
    end += float(rng.uniform(0.1, 0.3))
    demo.xy_free_at = end
    seg = Segment(UNKNOWN_SKILL, None, start, end, {"foreign": kind})
    demo.segments.append(seg)
    demo.now = end
    return seg


def _roll(rng: np.random.Generator) -> FloatArray:
    """A small rotation about the TCP's own x axis (the forearm)."""
    a = float(rng.uniform(0.35, 0.6)) * rng.choice([-1.0, 1.0])
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def insertion_points(skills: list[str], n: int, rng: np.random.Generator) -> list[int]:
    """Where ``n`` foreign motions go: after distinct ``move_to`` steps (nothing held, the
    hand up), the last one (the withdrawal at the end) only when needed; indices into
    ``skills``, after which the motion comes. Raises when the sequence has no ``move_to``."""
    after = [i for i, s in enumerate(skills) if s == "move_to"]
    inside = [i for i in after if i < len(skills) - 1]  # not the withdrawal at the end
    after = inside if len(inside) >= n else after
    if not after:
        raise HandlfdError(
            "foreign motions go after a move_to (the hand free and up); the sequence has none."
        )
    chosen = rng.permutation(after)[: min(n, len(after))].tolist()
    return sorted(int(i) for i in chosen) + [after[-1]] * max(0, n - len(after))
