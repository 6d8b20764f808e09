"""Segments no skill explains (thesis 5.2): marked unknown instead of named a skill.

The thesis's segmenter, shown a movement no template was made for, "will try to find an
existing skill to represent the observed movement and thus deliver meaningless
segmentation". Here every segment the segmenter cuts keeps its best skill, and is marked
``"unknown": true`` when

- its path turns more than its skill's does (``turning``: the total change of direction
  [rad] of the TCP's velocity while it moves faster than :data:`TURN_SPEED`): a skill is
  a reach, a descent, a rise or a push, made of a few straight strokes, while a wave,
  a shake or a circle in the air turns again and again. (The templates see a segment
  time-normalised to a few samples per feature: an oscillation falls between them.), or
- its hand rests away from every object longer than a skill's does (``still_away``: the
  longest time [s] the TCP moves slower than :data:`STILL_SPEED` farther than
  :data:`AWAY_M` from every object): a skill rests only at an object (a grasp, a release)
  or at the end of a rise, while a demonstrator who takes the hand away waits there.

The thresholds are calibrated on the training recordings (:func:`calibrate`: the segments
the segmenter cuts in them, a high quantile of their turning per skill and of their rests
away, plus a margin) and stored with the templates. Cuts are never changed: the marks are
added to the segments as they are.

The template score (``score``) decides nothing here: a marked segment stops ``program``,
and a low score marks few foreign motions (0-12 % of waves, shakes and circles at 1 % of
normal segments) while it marked the right skills of harsh-noise recordings at 4-15 Hz
(3 of 144 runs of ``benchmarks/bench_unseen.py --seed 580000`` refused at a margin of 0.5
below the training segments' 1 % quantile, 1 at 1.5) and of a demonstrator moving 1.5
times as fast (a pick up at -3.14, ``benchmarks/bench_batch.py``); with or without it the
foreign motions marked were the same.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from handlfd.processing.pipeline import Demonstration
from handlfd.recording.labels import Labels, Segment

FloatArray = NDArray[np.float64]

#: The TCP's direction counts where it moves faster than this [m/s] (slower, the direction
#: of the estimated velocity is mostly noise: at 5 cm/s harsh noise alone turned normal
#: segments past a threshold calibrated on realistic recordings).
TURN_SPEED = 0.1
#: The TCP's velocity is taken over this time [s] (a wave or a circle turns within it).
TURN_STEP_S = 0.1
#: The quantile of the training segments' turning the thresholds start from, and the margin.
TURN_QUANTILE = 0.99
TURN_MARGIN = 1.5
"""A skill's turning threshold is this factor times the quantile of its segments' turning
(at least :data:`TURN_FLOOR`; the margins were set on seeds 200-205)."""
TURN_FLOOR = 4.0
#: The hand rests below this speed [m/s], away from the objects beyond this distance [m].
STILL_SPEED = 0.03
AWAY_M = 0.10
#: The threshold of ``still_away``: this factor times the training segments' quantile
#: :data:`TURN_QUANTILE`, at least :data:`STILL_FLOOR_S`.
STILL_MARGIN = 1.5
STILL_FLOOR_S = 1.5

#: The keys :func:`mark_unknown` adds to a segment (a relabelled segment drops them).
UNKNOWN_KEYS = ("unknown", "turning", "unknown_why")


@dataclass(frozen=True)
class UnknownRule:
    """When a segment is unknown: its turning above ``turning_above[skill]`` [rad] (skills
    without one: ``turning_default``), or its hand resting away from the objects longer than
    ``still_away_above`` [s]."""

    turning_above: Mapping[str, float]
    turning_default: float
    still_away_above: float = np.inf
    n_segments: int = 0

    def to_json(self) -> dict[str, Any]:
        return {
            "turning_above": {k: round(float(v), 4) for k, v in self.turning_above.items()},
            "turning_default": round(float(self.turning_default), 4),
            "still_away_above_s": round(float(self.still_away_above), 4),
            "turn_speed": TURN_SPEED,
            "calibrated_on_segments": int(self.n_segments),
        }

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> UnknownRule:
        return cls(
            {str(k): float(v) for k, v in dict(data["turning_above"]).items()},
            float(data["turning_default"]),
            float(data["still_away_above_s"]),
            int(data.get("calibrated_on_segments", 0)),
        )

    def why(self, seg: Segment, turn: float, still: float) -> str | None:
        """Why ``seg`` (its turning ``turn``, its ``still_away``) is unknown, None when a
        skill explains it."""
        most = self.turning_above.get(str(seg.skill), self.turning_default)
        if turn > most:
            return f"path turns {turn:.1f} rad, more than {most:.1f}"
        if still > self.still_away_above:
            most = self.still_away_above
            return f"hand rests away from the objects {still:.1f} s, more than {most:.1f}"
        return None


def turning(demo: Demonstration, t0: float, t1: float) -> float:
    """The total change of direction [rad] of the TCP's velocity over ``[t0, t1]`` s.

    The velocity is the TCP's displacement per :data:`TURN_STEP_S` (the noise of the
    position estimate moves it less than a hand's motion in that time), counted where it
    is faster than :data:`TURN_SPEED`."""
    i0, i1 = (int(i) for i in np.searchsorted(demo.t, [t0, t1]))
    dt = float(demo.t[1] - demo.t[0]) if demo.t.size > 1 else 1.0
    step = max(1, int(round(TURN_STEP_S / dt)))
    p = demo.p_ref_tcp[i0 : i1 + 1 : step]
    v = np.diff(p, axis=0) / (step * dt)
    speed = np.linalg.norm(v, axis=1)
    moving = np.isfinite(speed) & (speed > TURN_SPEED)
    if moving.sum() < 2:
        return 0.0
    u = v[moving] / speed[moving, None]
    return float(np.arccos(np.clip((u[1:] * u[:-1]).sum(axis=1), -1.0, 1.0)).sum())


def still_away(demo: Demonstration, t0: float, t1: float) -> float:
    """The longest time [s] in ``[t0, t1]`` the TCP rests (slower than :data:`STILL_SPEED`)
    farther than :data:`AWAY_M` from every object; 0 without objects."""
    if demo.object_ids.size == 0 or demo.t.size < 2:
        return 0.0
    i0, i1 = (int(i) for i in np.searchsorted(demo.t, [t0, t1]))
    speed = np.linalg.norm(np.nan_to_num(demo.v_ref_tcp[i0 : i1 + 1]), axis=1)
    near = np.nan_to_num(demo.proximity[i0 : i1 + 1], nan=np.inf).min(axis=1)
    rests = np.concatenate([[0], ((speed < STILL_SPEED) & (near > AWAY_M)).astype(np.int8), [0]])
    edges = np.flatnonzero(np.diff(rests))
    longest = int((edges[1::2] - edges[::2]).max()) if edges.size else 0
    return longest * float(demo.t[1] - demo.t[0])


def mark_unknown(demo: Demonstration, labels: Labels, rule: UnknownRule | None) -> Labels:
    """``labels`` with every segment no skill explains marked ``"unknown": true``, with its
    ``turning`` and why; the others as they are (no rule: all as they are)."""
    if rule is None:
        return labels
    out = []
    for seg in labels:
        turn = turning(demo, seg.start, seg.end)
        why = rule.why(seg, turn, still_away(demo, seg.start, seg.end))
        if why is None:
            out.append(seg)
            continue
        extra = {**seg.extra, "unknown": True, "turning": round(turn, 2), "unknown_why": why}
        out.append(Segment(seg.skill, seg.object, seg.start, seg.end, extra))
    return Labels(tuple(out), labels.recording, labels.extra)


def calibrate(segmented: Iterable[tuple[Demonstration, Labels]]) -> UnknownRule:
    """The rule from the segments the segmenter cut in the training recordings (each
    demonstration with its predicted labels)."""
    turns: dict[str, list[float]] = {}
    still: list[float] = []
    for demo, labels in segmented:
        for seg in labels:
            turns.setdefault(str(seg.skill), []).append(turning(demo, seg.start, seg.end))
            still.append(still_away(demo, seg.start, seg.end))
    every_turn = np.concatenate([np.asarray(v) for v in turns.values()]) if turns else None
    default = (
        np.inf
        if every_turn is None
        else TURN_MARGIN * float(np.quantile(every_turn, TURN_QUANTILE))
    )
    most = {
        s: max(TURN_MARGIN * float(np.quantile(v, TURN_QUANTILE)), TURN_FLOOR)
        for s, v in turns.items()
        if len(v) >= 5
    }
    rest = (
        max(STILL_MARGIN * float(np.quantile(still, TURN_QUANTILE)), STILL_FLOOR_S)
        if still
        else np.inf
    )
    n = 0 if every_turn is None else every_turn.size
    return UnknownRule(most, default, rest, n)


def unknown_spans(labels: Labels) -> list[Segment]:
    """The segments marked unknown."""
    return [s for s in labels if s.unknown]


def unknown_sentence(seg: Segment) -> str:
    """A segment marked unknown in words: 'the motion from 21.10 s to 23.93 s (...)'."""
    why = seg.extra.get("unknown_why")
    return f"the motion from {seg.start:.2f} s to {seg.end:.2f} s" + (f" ({why})" if why else "")
