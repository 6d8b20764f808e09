"""Where the cuts between skills go, once the segmenter has chosen the skills.

The templates say which skill each stretch is; where one ends is sharper in the
signals the skill definitions name (``shared/spec/skills.md``): a rise starts and ends
where the TCP starts and stops climbing (:func:`rise_runs`, :func:`snap_to_rises`), and an
approach ends when its work is done: the fingers closed or opened, the hand off the pushed
object, the glide over (:func:`end_approaches`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from handlfd.processing.pipeline import Demonstration
from handlfd.recording import Segment
from handlfd.vocabulary import Skill, SkillConfig

if TYPE_CHECKING:
    from handlfd.segmentation.segmenter import SegmenterConfig

FloatArray = NDArray[np.float64]


def cut_times(t: FloatArray, bounds: list[int], rises: list[bool]) -> list[float]:
    """The time [s] of each cut at sample ``bounds[n]``. A cut between an approach and a
    rise is the first sample of the new state (:func:`snap_to_rises`,
    :func:`end_approaches`: the first that climbs, no longer climbs, no longer moves): the
    change came between it and the sample before, half a sample earlier on average. The
    first and the last cut are the demonstration's ends. (Every segment keeps its samples:
    a sample is in the segment whose span holds its time.)"""
    times = [float(t[b]) for b in bounds]
    if t.size > 1:
        half = 0.5 * float(t[1] - t[0])
        for n in range(1, len(bounds) - 1):
            if rises[n - 1] != rises[n]:
                times[n] -= half
    return times


#: A rise is walked out to its start and end from where it climbs faster than this share of
#: its peak vertical speed.
RISE_FLANK_SHARE = 0.25
#: ... to where its vertical speed changes slower than this share of its steepest change.
RISE_ONSET_SHARE = 0.1


def rise_runs(demo: Demonstration, config: SegmenterConfig) -> list[list[int]]:
    """The rises of the TCP as ``[start, end]`` sample indices: climbs faster than
    ``snap_rise_speed`` (hesitations under 0.25 s joined) by more than ``rise_min_m``,
    walked out, from where they climb faster than :data:`RISE_FLANK_SHARE` of their peak
    speed, to where the climb starts and to where it slows under ``rise_end_speed``: as far
    as the speed keeps changing faster than :data:`RISE_ONSET_SHARE` of the flank's steepest
    change: the TCP creeping up under a centimetre a second as the fingers open does not
    rise yet (realistic 24 Hz seed 56301: walked through the creep, the place was cut 0.28
    s early; harsh 8 Hz seed 84100: the stack 0.45 s early).

    A hesitation in which the TCP stops (slower than ``rise_end_speed``) joins only climbs
    that are each a rise: a bob of a centimetre beside a rise, the stop between, is not part
    of it (harsh 8 Hz seed 90205: a bob as the push ended, joined to the move_to's climb,
    cut the push 0.6 s early; 24 Hz seed 90301: one at the top read the move_to 0.23 s on).

    The climb starts where the vertical speed, walked back, stops falling, and ends where,
    walked on, it stops falling: a TCP that creeps up a centimetre while the fingers close
    (the closing fingers lift it) before the hand rises is still picking up (harsh 24 Hz
    seed 86004: the walk back went through 0.6 s of a creep at 1.5 cm/s and cut the pick
    up 1 s early), and one that creeps on as the hand glides on is no longer rising
    (realistic 4 Hz seed 56105: a locate's hop over its cube, walked on through the creep,
    lasted 1.6 s, longer than :data:`LOCATE_HOP_S`, and the glide read two locates). A
    creep faster than the snap speed is walked through from the fast climb to where the
    speed stops falling: to the dip between the creep and the climb (harsh 8 Hz seed 52001:
    the TCP crept up 1.5 cm at 3 cm/s, then rose; the pick up was cut 0.8 s early)."""
    vz = np.nan_to_num(demo.v_ref_tcp[:, 2])
    z = np.nan_to_num(demo.p_ref_tcp[:, 2])
    dt = float(demo.t[1] - demo.t[0])
    up = vz > config.snap_rise_speed
    d = np.diff(np.concatenate([[0], up.astype(np.int8), [0]]))
    runs: list[list[int]] = []
    for a, b in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True):
        # A rise with a hesitation is one rise, unless the TCP stopped climbing in it and
        # what climbed before or after the stop is too little to be a rise: a bob of the
        # hand (or of its noise) beside a rise is not part of it.
        if runs and (a - runs[-1][1]) * dt < 0.25:
            a0 = runs[-1][0]
            stopped = vz[runs[-1][1] : a].min() < config.rise_end_speed
            small = min(z[runs[-1][1]] - z[a0], z[min(b, z.size - 1)] - z[a]) < config.rise_min_m
            if not (stopped and small):
                runs[-1][1] = int(b)
                continue
        runs.append([int(a), int(b)])
    runs = [r for r in runs if z[min(r[1], z.size - 1)] - z[r[0]] > config.rise_min_m]
    # The threshold crossing lags the onset: walk out to where the climb really starts, and
    # to where the TCP stops climbing (the rise/fall feature's dead band).
    creep = 0.25 * config.snap_rise_speed
    for r in runs:
        # From where the climb is fast (not a creep before or after it, faster than the
        # snap speed but slower than a rise's flank).
        climb = vz[r[0] : r[1]]
        fast = np.flatnonzero(climb > RISE_FLANK_SHARE * climb.max())
        r[0], r[1] = r[0] + int(fast[0]), r[0] + int(fast[-1]) + 1
        # ... while it gathers (sheds) speed: slower than a tenth of the flank's steepest
        # change, the TCP creeps (the fingers closing, the hand settling), it does not rise.
        dv = np.diff(vz[max(r[0] - 1, 0) : r[1] + 1])
        gain = RISE_ONSET_SHARE * max(float(dv.max(initial=0.0)), 0.0)
        loss = RISE_ONSET_SHARE * min(float(dv.min(initial=0.0)), 0.0)
        while r[0] > 0 and creep < vz[r[0] - 1] < vz[r[0]] and vz[r[0]] - vz[r[0] - 1] >= gain:
            r[0] -= 1
        while (
            r[1] < z.size - 1
            and config.rise_end_speed < vz[r[1]] < vz[r[1] - 1]
            and vz[r[1]] - vz[r[1] - 1] <= loss
        ):
            r[1] += 1
    return runs


def snap_to_rises(
    demo: Demonstration,
    bounds: list[int],
    rises: list[bool],
    runs: list[list[int]],
    snap_s: float,
) -> list[int]:
    """Put each cut between an approach and a rise where the rise (of ``runs``, from
    :func:`rise_runs`) starts or ends.

    The rise is the most distinctive event (thesis 3.6.3): its start and end are
    where the TCP starts and stops climbing, sharper than any template's sense
    of where a skill ends. Cuts move at most ``snap_s`` [s], or to the rise's start or end
    however far when it lies inside the segment read as the rise: a TCP that rose, then
    bobbed up a few millimetres under noise, had its rise read on through the bob
    (realistic 8 Hz seed 50304: a move_with ended 0.55 s late), and one whose place ended
    1 s before the climb started read the last second of the place as the rise's (harsh
    4 Hz seed 86303).
    """
    dt = float(demo.t[1] - demo.t[0])
    last = demo.t.size - 1
    starts = np.array([r[0] for r in runs], dtype=np.int64)
    ends = np.array([min(r[1], last) for r in runs], dtype=np.int64)
    limit = int(round(snap_s / dt))
    out = list(bounds)
    for n in range(1, len(bounds) - 1):
        before, after = rises[n - 1], rises[n]
        if before == after:
            continue
        targets = (
            starts if after else ends
        )  # approach -> rise: its start; rise -> approach: its end
        if targets.size == 0:
            continue
        best = int(targets[np.argmin(np.abs(targets - bounds[n]))])
        # The rise's own start or end, inside the segment read as the rise, is where it
        # starts or ends however far the cut is from it.
        inside = bounds[n] < best < bounds[n + 1] if after else out[n - 1] < best < bounds[n]
        if (inside or abs(best - bounds[n]) <= limit) and out[n - 1] < best < bounds[n + 1]:
            out[n] = best
    return out


#: An approach's defining event ends at most this long [s] before the rise after it starts.
APPROACH_END_S = 0.6


def _approach_end_samples(t: FloatArray) -> int:
    """:data:`APPROACH_END_S` in samples of the time base ``t`` (one at least)."""
    return max(1, int(round(APPROACH_END_S / float(t[1] - t[0]))))


def end_approaches(demo: Demonstration, bounds: list[int], skills: list[Skill]) -> list[int]:
    """Move each cut from an approach to a rise back to where the approach's work ended.

    By the skill definitions the rise begins when the approach has done its work, not
    when the TCP starts to climb: a pick up ends when the fingers have closed, a place
    or stack when they have opened, a push when the hand has left the object, a locate
    when its glide ends. Demonstrators often pause before climbing; the cut goes to the
    end of the fingers' motion (grasp, release), of the hand's motion across the table
    (a push), or of the hand's motion (a locate's glide ends when the hand rises or stops:
    one that comes down behind its cube after the hop ends once it is down, not when it
    stops travelling) within :data:`APPROACH_END_S` before the climb: where it last ran
    faster than a tenth of its peak there. (The hand's slowest moment instead put a
    push's cut 0.5 s early at 4 Hz, before the hand had left the cube.)
    """
    window = _approach_end_samples(demo.t)
    signals = _work_signals(demo)
    out = list(bounds)
    for n in range(1, len(bounds) - 1):
        approach, rise = skills[n - 1], skills[n]
        if approach.rises or not rise.rises:
            continue
        lo = max(out[n - 1] + 1, bounds[n] - window)
        if lo >= bounds[n]:
            continue
        last = _last_at_work(signals, approach, lo, bounds[n])
        if last is not None and last + 1 < bounds[n]:
            out[n] = last + 1
    return out


def _work_signals(demo: Demonstration) -> dict[str, FloatArray]:
    """The signals an approach's work shows in: the fingers' speed (grasp, release), the
    hand's (a locate) and the hand's across the table (a push)."""
    dt = float(demo.t[1] - demo.t[0])
    v = np.nan_to_num(demo.v_ref_tcp)
    return {
        "fingers": np.abs(np.gradient(np.nan_to_num(demo.aperture), dt)),
        "glide": np.linalg.norm(v, axis=1),
        "across": np.linalg.norm(v[:, :2], axis=1),
    }


def _last_at_work(signals: dict[str, FloatArray], approach: Skill, lo: int, hi: int) -> int | None:
    """The last sample from ``lo`` to ``hi`` at which the approach's work goes on (its
    signal faster than a tenth of its peak there), None if none."""
    fingers = approach.grasps or approach.releases
    name = "fingers" if fingers else "glide" if approach.name == "locate" else "across"
    part = signals[name][lo : hi + 1]
    moving = np.flatnonzero(part > max(0.1 * float(part.max()), 0.01 if fingers else 0.02))
    return lo + int(moving[-1]) if moving.size else None


def works_to_their_ends(
    demo: Demonstration, segments: Sequence[Segment], skill_config: SkillConfig
) -> tuple[bool, ...]:
    """For each segment, whether it is an approach at its work (the fingers, the glide, the
    push: :func:`end_approaches`) within a sample of its end: cut where the work ended, not
    at the start of a climb that came later than :data:`APPROACH_END_S` after it (where
    :func:`end_approaches` no longer looks)."""
    t = demo.t
    window = _approach_end_samples(t)
    signals = _work_signals(demo)
    out = []
    for seg in segments:
        skill = skill_config.skills[str(seg.skill)]
        hi = int(np.clip(np.searchsorted(t, seg.end - 1e-9), 0, t.size - 1))
        lo = max(int(np.searchsorted(t, seg.start)), hi - window)
        last = None if skill.rises or lo >= hi else _last_at_work(signals, skill, lo, hi)
        out.append(last is not None and last + 2 >= hi)
    return tuple(out)


__all__ = [
    "APPROACH_END_S",
    "cut_times",
    "end_approaches",
    "rise_runs",
    "snap_to_rises",
    "works_to_their_ends",
]
