"""Segments no skill explains (thesis 5.2): marked unknown instead of named a skill.

The thesis's segmenter, shown a movement no template was made for, "will try to find an
existing skill to represent the observed movement and thus deliver meaningless
segmentation". Here every segment the segmenter cuts keeps its best skill, and is marked
``"unknown": true`` when

- its path turns more than its skill's does (``turning``: the total change of direction
  [rad] of the TCP's velocity while it moves faster than :data:`TURN_SPEED`, the most
  within any :data:`TURN_WINDOW_S`): a skill is
  a reach, a descent, a rise or a push, made of a few straight strokes, while a wave,
  a shake or a circle in the air turns again and again. (The templates see a segment
  time-normalised to a few samples per feature: an oscillation falls between them.), or
- its path circles more than a skill's does (``winding``: within any
  :data:`WIND_WINDOW_S`, how far the TCP's direction keeps turning the same way in the
  plane the path spans there, :func:`winding`; a circle in the air winds a whole turn,
  while a skill's turns go back and forth, and a small circle drawn slowly turns too
  little in total for ``turning``), or
- its hand shakes more than a skill's does (``shaking``: back and forth again and again
  faster than the smoothing keeps, :func:`shaking`; the processed TCP is smoothed at
  under 2 Hz and shows almost nothing of a hand shaken 3 times a second), or
- its hand rests away from every object longer than a skill's does (``still_away``: the
  longest rest of the TCP farther than :data:`AWAY_M` from every object and higher than
  a glide, :func:`still_away`): a skill rests only at an object (a grasp, a release), low
  over the table (a locate or a push about to glide) or briefly at the end of a rise,
  while a demonstrator who takes the hand away waits there.

The thresholds are calibrated on the training recordings (:func:`calibrate`: the segments
the segmenter cuts in them, a high quantile of their turning per skill, of their winding,
shaking and rests away, plus a margin) and stored with the templates. Cuts are never
changed: the marks are added to the segments as they are.

The template score (``score``) decides nothing here: a marked segment stops ``program``,
and a low score marks few foreign motions (0-12 % of waves, shakes and circles at 1 % of
normal segments) while it marked the right skills of harsh-noise recordings at 4-15 Hz
(3 of 144 runs of ``benchmarks/bench_unseen.py --seed 580000`` refused at a margin of 0.5
below the training segments' 1 % quantile, 1 at 1.5) and of a demonstrator moving 1.5
times as fast (a pick up at -3.14, ``benchmarks/bench_batch.py``); with or without it the
foreign motions marked were the same.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from handlfd.processing.align import true_runs
from handlfd.processing.pipeline import Demonstration
from handlfd.recording.labels import Labels, Segment

FloatArray = NDArray[np.float64]

#: The TCP's direction counts where it moves faster than this [m/s] (slower, the direction
#: of the estimated velocity is mostly noise: at 5 cm/s harsh noise alone turned normal
#: segments past a threshold calibrated on realistic recordings).
TURN_SPEED = 0.1
#: The TCP's velocity is taken over this time [s] (a wave or a circle turns within it).
TURN_STEP_S = 0.1
#: The turning is the most within any stretch this long [s] (a wave, a shake or a circle turns
#: again and again within it; a long slow push only sums its noise over a longer time:
#: bench seed 1789300, harsh 8 Hz, a 7 s push turned 12.7 rad in all, 8.6 within 3 s).
TURN_WINDOW_S = 3.0
#: The quantile of the training segments' turning the thresholds start from, and the margin.
TURN_QUANTILE = 0.99
TURN_MARGIN = 1.5
"""A skill's turning threshold is this factor times the quantile of its segments' turning
(at least :data:`TURN_FLOOR`; the margins were set on seeds 200-205)."""
TURN_FLOOR = 4.0
#: The hand rests where it moves slower than :data:`STILL_SPEED` [m/s] (through moments
#: faster than that shorter than :data:`STILL_BRIDGE_S` [s]: the estimated speed of a held
#: hand in harsh noise reaches 4 cm/s), away from the objects beyond :data:`AWAY_M` [m]
#: and above the table by more than :data:`AWAY_HEIGHT_M` [m]: lower, the hand is about to
#: glide (a locate, a push: over a single 6 cm cube, up to 4.5 cm above it; a slow
#: demonstrator waited 1.9 s there, 13 cm from the cube, before a locate). The pauses away
#: that benchmarks/bench_unknown.py inserts rest 14 cm up or higher (seeds 200-207). (Over
#: a stack a glide runs higher: a wait before it there is still read as a pause away.)
STILL_SPEED = 0.03
STILL_BRIDGE_S = 0.3
AWAY_M = 0.10
AWAY_HEIGHT_M = 0.12
#: The threshold of ``still_away``: this factor times the training segments' quantile
#: :data:`TURN_QUANTILE`, at least :data:`STILL_FLOOR_S` (on seeds 200-215 the training
#: segments' rests reach 1.4 s, the pauses' (held 2-3.5 s) start at 1.7 s).
STILL_MARGIN = 1.5
STILL_FLOOR_S = 1.5

#: :func:`winding` looks at windows this long [s], this far apart [s], and counts a step's
#: turn (over :data:`TURN_STEP_S`) up to :data:`WIND_STEP_RAD` (a direction flipped where
#: the hand stops, or noise, is not a circle; a circle of a round a second turns 0.6 rad).
WIND_WINDOW_S = 2.5
WIND_STEP_S = 0.25
WIND_STEP_RAD = 0.6
#: The threshold of ``winding``: this factor times the training segments' quantile
#: :data:`TURN_QUANTILE`, at least :data:`WIND_FLOOR` [rad] (half a turn).
WIND_MARGIN = 1.5
WIND_FLOOR = np.pi
#: :func:`shaking` looks at windows this long [s], this far apart [s], for this many lobes
#: (a shake goes back and forth at least this often in a window; a fast reach that the
#: smoothing cannot follow leaves two or three).
SHAKE_WINDOW_S = 1.5
SHAKE_STEP_S = 0.25
SHAKE_LOBES = 5
#: The threshold of ``shaking``: this factor times the training segments' quantile
#: :data:`TURN_QUANTILE`, at least :data:`SHAKE_FLOOR_M`.
SHAKE_MARGIN = 1.5
SHAKE_FLOOR_M = 0.005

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
    shaking_above: float = np.inf
    winding_above: float = np.inf

    def to_json(self) -> dict[str, Any]:
        return {
            "turning_above": {k: round(float(v), 4) for k, v in self.turning_above.items()},
            "turning_default": round(float(self.turning_default), 4),
            "still_away_above_s": round(float(self.still_away_above), 4),
            "shaking_above_m": round(float(self.shaking_above), 5),
            "winding_above": round(float(self.winding_above), 4),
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
            float(data.get("shaking_above_m", np.inf)),
            float(data.get("winding_above", np.inf)),
        )

    def why(
        self, seg: Segment, turn: float, still: float, shake: float = 0.0, wind: float = 0.0
    ) -> str | None:
        """Why ``seg`` (its ``turning``, ``still_away``, ``shaking`` and ``winding``) is
        unknown, None when a skill explains it."""
        most = self.turning_above.get(str(seg.skill), self.turning_default)
        if turn > most:
            return f"path turns {turn:.1f} rad, more than {most:.1f}"
        if wind > self.winding_above:
            return f"path circles {wind:.1f} rad one way, more than {self.winding_above:.1f}"
        if shake > self.shaking_above:
            return (
                f"hand shakes back and forth by {1000 * shake:.0f} mm, more than "
                f"{1000 * self.shaking_above:.0f}"
            )
        if still > self.still_away_above:
            most = self.still_away_above
            return f"hand rests away from the objects {still:.1f} s, more than {most:.1f}"
        return None


def turning(demo: Demonstration, t0: float, t1: float) -> float:
    """The total change of direction [rad] of the TCP's velocity over ``[t0, t1]`` s, the
    most within any :data:`TURN_WINDOW_S`.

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
    turns = np.arccos(np.clip((u[1:] * u[:-1]).sum(axis=1), -1.0, 1.0))
    at = np.flatnonzero(moving)[1:] * step * dt  # each turn's time from t0
    if at[-1] <= TURN_WINDOW_S:
        return float(turns.sum())
    summed = np.concatenate([[0.0], np.cumsum(turns)])
    ends = np.searchsorted(at, at + TURN_WINDOW_S, side="right")
    return float(np.max(summed[ends] - summed[: at.size]))


def winding(demo: Demonstration, t0: float, t1: float) -> float:
    """How far [rad] the TCP's path circles one way in ``[t0, t1]`` s: in the window of
    :data:`WIND_WINDOW_S` where it is largest, the range of the summed signed turns of the
    TCP's direction (its displacement per :data:`TURN_STEP_S`, where faster than
    :data:`TURN_SPEED`) in the plane the window's path spans (its two principal axes),
    each step's turn counted up to :data:`WIND_STEP_RAD`.

    The plane is the path's own: seen in a fixed plane nearly square to it, a glide that
    hops over its cube (down, up over, down) turns one way through a whole turn where its
    small sideways drift changes sign (bench seed 1088100: 4.7 rad in the xz plane of a
    glide along y; 2.1 rad in its own plane), while a circle winds as much in its plane
    as in the frame's nearest one."""
    i0, i1 = (int(i) for i in np.searchsorted(demo.t, [t0, t1]))
    if demo.t.size < 2 or i1 - i0 < 2:
        return 0.0
    dt = float(demo.t[1] - demo.t[0])
    step = max(1, int(round(TURN_STEP_S / dt)))
    p = demo.p_ref_tcp[i0 : i1 + 1 : step]
    v = np.diff(p, axis=0) / (step * dt)
    n = max(2, int(round(WIND_WINDOW_S / (step * dt))))
    hop = max(1, int(round(WIND_STEP_S / (step * dt))))
    best = 0.0
    for w in range(0, max(1, v.shape[0] - n + 1), hop):
        path = p[w : w + n + 1]
        path = path[np.isfinite(path).all(axis=1)]
        if path.shape[0] < 4:
            continue
        axes = np.linalg.svd(path - path.mean(axis=0), full_matrices=False)[2][:2]
        plane = v[w : w + n] @ axes.T
        keep = np.isfinite(plane).all(axis=1) & (np.linalg.norm(plane, axis=1) > TURN_SPEED)
        if keep.sum() < 3:
            continue
        angle = np.arctan2(plane[keep, 1], plane[keep, 0])
        turns = np.angle(np.exp(1j * np.diff(angle)))
        wound = np.concatenate([[0.0], np.cumsum(np.clip(turns, -WIND_STEP_RAD, WIND_STEP_RAD))])
        best = max(best, float(wound.max() - wound.min()))
    return best


def shaking(demo: Demonstration, t0: float, t1: float) -> float:
    """How far [m] the hand shakes back and forth in ``[t0, t1]`` s: in the window of
    :data:`SHAKE_WINDOW_S` where it is largest, the hand's fast motion
    (``demo.hand_fast``) along its main direction, split into lobes where it changes sign,
    and the :data:`SHAKE_LOBES`-th largest lobe's peak. 0 where the fast motion is not
    known (a sparse hand stream, or a demonstration processed before it was kept)."""
    i0, i1 = (int(i) for i in np.searchsorted(demo.t, [t0, t1]))
    fast = demo.hand_fast[i0 : i1 + 1]
    if fast.shape[0] < 4:
        return 0.0
    dt = float(demo.t[1] - demo.t[0])
    n = max(4, int(round(SHAKE_WINDOW_S / dt)))
    step = max(1, int(round(SHAKE_STEP_S / dt)))
    best = 0.0
    for a in range(0, max(1, fast.shape[0] - n + 1), step):
        x = fast[a : a + n]
        x = x[np.all(np.isfinite(x), axis=1)]
        if x.shape[0] < 4:
            continue
        x = x - x.mean(axis=0)
        axis = np.linalg.eigh(x.T @ x)[1][:, -1]
        along = x @ axis
        starts = np.flatnonzero(np.diff(np.signbit(along))) + 1
        lobes = np.maximum.reduceat(np.abs(along), np.concatenate([[0], starts]))
        if lobes.size >= SHAKE_LOBES:
            best = max(best, float(np.sort(lobes)[-SHAKE_LOBES]))
    return best


def _resting(v: FloatArray, dt: float) -> NDArray[np.bool_]:
    """Where the TCP (its velocity ``v`` (T, 3)) rests: slower than :data:`STILL_SPEED`,
    and through moments faster than that shorter than :data:`STILL_BRIDGE_S` (harsh noise
    lifts a held hand's estimated speed above it now and then)."""
    slow = np.linalg.norm(np.nan_to_num(v, nan=np.inf), axis=1) < STILL_SPEED
    out = slow.copy()
    for a, b in true_runs(~slow):
        if a > 0 and b < slow.size and (b - a) * dt < STILL_BRIDGE_S:  # between two rests
            out[a:b] = True
    return out


def _rests_away(demo: Demonstration) -> list[tuple[int, int]]:
    """The TCP's rests (:func:`_resting`) farther than :data:`AWAY_M` from every object and
    higher than :data:`AWAY_HEIGHT_M`, as half-open ranges of samples; none without objects."""
    if demo.object_ids.size == 0 or demo.t.size < 2:
        return []
    near = np.nan_to_num(demo.proximity, nan=np.inf).min(axis=1)
    high = np.nan_to_num(demo.p_ref_tcp[:, 2], nan=-np.inf) > AWAY_HEIGHT_M
    resting = _resting(demo.v_ref_tcp, float(demo.t[1] - demo.t[0]))
    return true_runs(resting & (near > AWAY_M) & high)


def _longest_rest(demo: Demonstration, rests: list[tuple[int, int]], t0: float, t1: float) -> float:
    """The longest of ``rests`` [s] that reaches into ``[t0, t1]``."""
    i0, i1 = (int(i) for i in np.searchsorted(demo.t, [t0, t1]))
    longest = max((b - a for a, b in rests if b > i0 and a <= i1), default=0)
    return longest * float(demo.t[1] - demo.t[0]) if longest else 0.0


def still_away(demo: Demonstration, t0: float, t1: float) -> float:
    """The longest time [s] the TCP rests (:func:`_resting`) farther than :data:`AWAY_M`
    from every object and higher than :data:`AWAY_HEIGHT_M`, in a rest that reaches into
    ``[t0, t1]``: a rest is measured whole, also where a cut falls inside it (the hand waits
    away, then the next skill starts: the segmenter may cut anywhere in the wait); 0
    without objects."""
    return _longest_rest(demo, _rests_away(demo), t0, t1)


def _measured(
    demo: Demonstration, labels: Labels
) -> Iterator[tuple[Segment, float, float, float, float]]:
    """Each segment with its ``turning``, ``still_away``, ``shaking`` and ``winding`` (the
    rests away found once for the demonstration)."""
    rests = _rests_away(demo)
    for seg in labels:
        t0, t1 = seg.start, seg.end
        still = _longest_rest(demo, rests, t0, t1)
        yield seg, turning(demo, t0, t1), still, shaking(demo, t0, t1), winding(demo, t0, t1)


def mark_unknown(demo: Demonstration, labels: Labels, rule: UnknownRule | None) -> Labels:
    """``labels`` with every segment no skill explains marked ``"unknown": true``, with its
    ``turning`` and why; the others as they are (no rule: all as they are)."""
    if rule is None:
        return labels
    out = []
    for seg, turn, still, shake, wind in _measured(demo, labels):
        why = rule.why(seg, turn, still, shake, wind)
        if why is None:
            out.append(seg)
            continue
        extra = {**seg.extra, "unknown": True, "turning": round(turn, 2), "unknown_why": why}
        out.append(Segment(seg.skill, seg.object, seg.start, seg.end, extra))
    return Labels(tuple(out), labels.recording, labels.extra)


def _threshold(values: Sequence[float] | FloatArray, margin: float, floor: float) -> float:
    """``margin`` times the :data:`TURN_QUANTILE` quantile of ``values``, at least ``floor``;
    infinite (nothing marked) without values."""
    if len(values) == 0:
        return np.inf
    return max(margin * float(np.quantile(values, TURN_QUANTILE)), floor)


def calibrate(segmented: Iterable[tuple[Demonstration, Labels]]) -> UnknownRule:
    """The rule from the segments the segmenter cut in the training recordings (each
    demonstration with its predicted labels)."""
    turns: dict[str, list[float]] = {}
    still: list[float] = []
    shakes: list[float] = []
    winds: list[float] = []
    for demo, labels in segmented:
        for seg, turn, rest, shake, wind in _measured(demo, labels):
            turns.setdefault(str(seg.skill), []).append(turn)
            still.append(rest)
            shakes.append(shake)
            winds.append(wind)
    every_turn = np.concatenate([np.asarray(v) for v in turns.values()]) if turns else []
    most = {s: _threshold(v, TURN_MARGIN, TURN_FLOOR) for s, v in turns.items() if len(v) >= 5}
    return UnknownRule(
        most,
        _threshold(every_turn, TURN_MARGIN, -np.inf),
        _threshold(still, STILL_MARGIN, STILL_FLOOR_S),
        len(every_turn),
        _threshold(shakes, SHAKE_MARGIN, SHAKE_FLOOR_M),
        _threshold(winds, WIND_MARGIN, WIND_FLOOR),
    )


def unknown_spans(labels: Labels) -> list[Segment]:
    """The segments marked unknown."""
    return [s for s in labels if s.unknown]


def unknown_sentence(seg: Segment) -> str:
    """A segment marked unknown in words: 'the motion from 21.10 s to 23.93 s (...)'."""
    why = seg.extra.get("unknown_why")
    return f"the motion from {seg.start:.2f} s to {seg.end:.2f} s" + (f" ({why})" if why else "")
