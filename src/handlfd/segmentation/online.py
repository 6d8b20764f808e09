"""Segmentation while the demonstration is recorded: each segment once it is final.

:class:`OnlineSegmenter` is fed the hand and marker samples as they arrive (any rate,
gaps, markers that arrive late). An update processes a window of the samples: the last
``window_s`` seconds, or from ``margin_s`` before the end of the last emitted segment (the
cut) if that is earlier. It segments the window from the cut on with the offline
segmenter (the same templates and grammar), told which skill and object end at the cut
and that the demonstration goes on (``SegmenterConfig.open_end``: the window's last
segment may be a skill that has only begun, judged by what rules it out so far, so a
segment is cut off as soon as the next one shows, not once the next one has ended).
The work of an update so depends on how long ago the last cut was (at most
``max_pending_s``), not on how long the recording is.

A segment of an update is final, and emitted, when the cut that ends it

- lies at least ``settle_s`` and :data:`LOOKAHEAD_SAMPLES` hand samples before the newest
  sample (the look-ahead the filters, the candidate cuts and the templates need to see
  what follows it),
- lies, with the segment after it (whose skill the grammar ties to its own), before every
  stretch the processing may still rewrite: an object's marker lost near the hand (the
  gap is filled from what follows it: carried, pushed or left there; an object carried
  off, the fingers closed round it and lifted, from where it is let go, unless the cut is
  an approach's at the start of the climb, its work ended before: that cut moved back to
  the work as the window grew, harsh 12 Hz seed 610), or the hand lost (a rise followed
  by an approach need not wait for the approach: its skill follows from the emitted
  segment before it, its end from the TCP's climb; for a marker's gap only),
- does not end a glide (a locate, or a push whose cube never slides) followed by a short
  move_to that the segmenter may still merge with a glide after it (a hop over the object
  in the middle of one glide; under way, the move_to lasts to its climb's top while the
  hand is over the object, and the glide after it passes beside the object:
  :mod:`~handlfd.segmentation.hops`), nor an approach followed by the window's last segment,
  another approach still under way (the rest of the same approach may read as another
  until it is done), and
- was put there by the update before (``tolerance_s``), after the same skill and object
  and before a rise again (or an approach again: which approach follows a carry, or
  which object the hand reaches for next, may still change; the skills the grammar ties
  together, pick_up then move_with or locate then move_to, are both rises), or ends an
  approach before a rise that the update before read under way (the same skill, object
  and start) and whose work (the fingers, the glide, the push) went on to the cut.

A cut pending longer than ``max_pending_s`` is emitted once it is old enough, whatever
else holds it back (the window stays bounded).

Updates come ``update_s`` apart, sooner (``confirm_s`` after) when a cut was found and
needs its second look, at once when the hand's raw TCP turns (its climb starts or stops:
where every cut lies, :class:`~handlfd.segmentation.turns.TurnWatch`) and every
``confirm_s`` after that for :data:`TURN_LOOK_S` until one has emitted every cut it found,
the last after the turn before, at once when what held the cuts back has come (the marker
or the hand seen again, the gap's filling done), once a glide held for a hop can be none
(the move_to after it has lasted ``LOCATE_HOP_S``), and never while nothing can change: no
new hand sample, or the marker or the hand that holds the cuts back not seen again yet.
An emitted segment never changes: the next one starts where it ends. ``finish()`` emits
the rest, the last one ending with the recording, the first following the emitted ones.
Each emitted segment carries ``final_at``: the recording time [s] of the newest sample when
it was emitted. An update runs with one BLAS thread: its matrices are small, and a second
thread doubled its CPU time for no gain in wall time.

The stage does not process a recording itself (processing -> mapping -> features is the
workflow's): it takes that chain as a callable, ``process(recording) -> Demonstration``.
"""

from __future__ import annotations

import bisect
from collections.abc import Callable, Mapping
from dataclasses import fields, replace
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from handlfd.errors import HandlfdError
from handlfd.processing.pipeline import Demonstration
from handlfd.recording import Labels, Recording, Segment
from handlfd.recording import format as fmt
from handlfd.segmentation.boundaries import works_to_their_ends
from handlfd.segmentation.hops import HopUnderWay, hop_over_at, hop_under_way, may_be_a_hop
from handlfd.segmentation.rows import Rows, row_key
from handlfd.segmentation.templates import Templates
from handlfd.segmentation.turns import TurnWatch
from handlfd.segmentation.unsettled import Holdup, Unsettled, unsettled_from
from handlfd.vocabulary import SkillConfig, default_skill_config

FloatArray = NDArray[np.float64]
Process = Callable[[Recording], Demonstration]

#: Hand samples a window holds at least (processing needs fmt.MIN_HAND_SAMPLES usable ones).
MIN_WINDOW_SAMPLES = fmt.MIN_HAND_SAMPLES + 2
#: A cut is final only once this many hand samples came after it (the smoother's look-ahead
#: at a low rate).
LOOKAHEAD_SAMPLES = 3
#: After the hand turned (its climb started or stopped), updates come every ``confirm_s``
#: for this long [s] until one has emitted every cut it found, the last after the turn
#: before: the processed TCP (smoothed, at the window's end) shows the turn a little after
#: the raw one.
TURN_LOOK_S = 0.3
#: A push whose cube is no faster than this [m/s] in the window may be a glide (2 cm/s
#: offline): a resting cube's speed near the window's end is noisier (harsh 12 Hz seed
#: 407: 3.5 cm/s where a pushed cube's is 11 cm/s or more).
MAY_GLIDE_M_S = 0.05
_DEMO_FIXED = {"object_ids", "feature_names", "T_ref_cam", "t_end"}


def _crop(demo: Demonstration, start: int) -> Demonstration:
    """The demonstration from sample ``start`` on."""
    names = [f.name for f in fields(demo) if f.name not in _DEMO_FIXED]
    return replace(demo, **{name: getattr(demo, name)[start:] for name in names})


class OnlineSegmenter:
    """Segments a demonstration while it is recorded, each segment once it is final.

    Parameters
    ----------
    process : callable
        ``process(recording) -> Demonstration``: processing, mapping and features (in the
        workflow: ``lambda rec: workflow.process(rec).demonstration``).
    templates : Templates, optional
        The skill templates (default: the ones shipped with handlfd).
    update_s : float
        Longest recording time [s] between two updates (a window processed and segmented).
    settle_s : float
        A cut is final only this long [s] before the newest sample (the look-ahead).
    confirm_s : float
        An update that finds a new cut is followed by one this long [s] after it (or once
        the cut is ``settle_s`` old): the second look.
    tolerance_s : float
        A cut has stayed put when two updates put it within this [s].
    margin_s : float
        The window starts at least this long [s] before the last emitted cut (the filters
        settle there).
    window_s : float
        The window spans at least this long [s]: the processing's statistics (noise, the
        aperture's range and mean) are the window's, and in a noisy recording they need
        this much of it to come close to the whole recording's.
    max_pending_s : float
        A cut this long [s] after the last emitted one is emitted once it is old enough,
        whatever else holds it back.
    meta : mapping, optional
        The recording's ``meta.json``, which the processing reads (its ``camera_up``: the
        up direction of a recording without marker 0); :func:`replay` adds the entries of
        the recording it replays that this does not set.
    turns : bool
        Update, besides every ``update_s``, as soon as the hand's climb starts or stops
        (:class:`~handlfd.segmentation.turns.TurnWatch`): where every cut lies.

    Attributes
    ----------
    window_rows : list of int
        The hand and marker rows each update processed.
    """

    def __init__(
        self,
        process: Process,
        templates: Templates | None = None,
        *,
        update_s: float = 2.0,
        settle_s: float = 0.5,
        confirm_s: float = 0.15,
        tolerance_s: float = 0.15,
        margin_s: float = 2.0,
        window_s: float = 16.0,
        max_pending_s: float = 12.0,
        search: Literal["greedy", "optimal"] = "optimal",
        skill_config: SkillConfig | None = None,
        meta: Mapping[str, Any] | None = None,
        turns: bool = True,
    ) -> None:
        positive = {"update_s": update_s, "settle_s": settle_s, "confirm_s": confirm_s}
        positive["max_pending_s"] = max_pending_s
        for name, value in positive.items():
            if not (np.isfinite(value) and value > 0):
                raise HandlfdError(f"{name} must be a positive number of seconds, got {value}.")
        at_least_0 = {"tolerance_s": tolerance_s, "margin_s": margin_s, "window_s": window_s}
        for name, value in at_least_0.items():
            if not (np.isfinite(value) and value >= 0):
                raise HandlfdError(f"{name} must be 0 s or more, got {value}.")
        from handlfd.segmentation.api import load_templates

        self._process = process
        self.templates = templates or load_templates(None)
        self.update_s, self.settle_s, self.confirm_s = update_s, settle_s, confirm_s
        self.tolerance_s, self.margin_s, self.window_s = tolerance_s, margin_s, window_s
        self.max_pending_s = max_pending_s
        self.search = search
        self.skill_config = skill_config or default_skill_config()
        self.meta: dict[str, Any] = dict(meta or {})
        self._hand, self._markers, self._frames = Rows(), Rows(), Rows()
        self._emitted: list[Segment] = []
        self._previous: tuple[Segment, ...] = ()  # the last update's segments after the cut
        self._due = -np.inf  # the recording time of the next update
        self._hand_rows_then = 0  # hand rows at the last update
        self._unsettled = Unsettled(-np.inf, None, np.inf, -np.inf)  # what may be rewritten
        self._glides: tuple[bool, ...] = ()  # which of the update's segments glide
        self._worked: tuple[bool, ...] = ()  # ... are approaches cut where their work ended
        self._hop = HopUnderWay()  # what the window's end tells of a hop under way
        self._holdup: Holdup | None = None  # what the cuts wait for
        self._rise_next = False  # the last emitted segment is an approach cut from a rise
        self.now = -np.inf  # the newest sample's time [s]
        self.updates = 0
        self.window_rows: list[int] = []
        self._finished = False
        self._watch = TurnWatch() if turns else None  # the climb starting or stopping
        self._looking_until = -np.inf  # look every confirm_s until then [s] (a turn)
        self._blas: Any = None  # threadpoolctl's controller of the BLAS libraries

    # -- feeding -------------------------------------------------------------------------

    def add_hand(
        self, t: float, keypoints: FloatArray, keypoint_t: FloatArray | None = None
    ) -> list[Segment]:
        """One hand sample at ``t`` [s]: (21, 3) keypoints in the camera frame [m], NaN
        where not estimated (``keypoint_t``: each keypoint's own time stamp, default
        ``t``); the segments that became final."""
        kp = np.asarray(keypoints, dtype=np.float64).reshape(fmt.N_KEYPOINTS, 3)
        kt = np.full(fmt.N_KEYPOINTS, float(t)) if keypoint_t is None else keypoint_t
        kt = np.where(np.all(np.isfinite(kp), axis=-1), np.asarray(kt, dtype=np.float64), np.nan)
        self._hand.add(float(t), np.array([float(t)]), kt, kp)
        if self._watch is not None and self._watch.add(float(t), kp):
            self._due = min(self._due, float(t))
            self._looking_until = float(t) + TURN_LOOK_S
        if self._holdup is not None and np.isfinite(kp[fmt.TCP_KEYPOINTS]).all():
            self._holdup.seen(-1, float(t))
        return self._advance(float(t))

    def add_marker(
        self,
        t: float,
        marker: int,
        position: FloatArray,
        quaternion: FloatArray | None = None,
    ) -> list[Segment]:
        """Marker ``marker`` seen at ``t`` [s] (it may arrive late): its centre [m] in the
        camera frame and, with ``quaternion`` (x, y, z, w), its pose; the segments that
        became final."""
        if not (isinstance(marker, int | np.integer) and 0 <= int(marker) < fmt.N_MARKERS):
            raise HandlfdError(f"marker must be 0 to {fmt.N_MARKERS - 1}, got {marker!r}.")
        mt, mp = np.full(fmt.N_MARKERS, np.nan), np.full((fmt.N_MARKERS, 3), np.nan)
        mt[marker], mp[marker] = t, position
        if quaternion is None:
            return self.add_marker_row(mt, mp)
        mq = np.full((fmt.N_MARKERS, 4), np.nan)
        mq[marker] = quaternion
        return self.add_frame_row(mt, mp, mq)

    def add_marker_row(self, marker_t: FloatArray, marker_p: FloatArray) -> list[Segment]:
        """One row of the marker centres (object_trajectory.csv): (8,) times, (8, 3)
        centres, NaN where a marker was not seen."""
        mt = np.asarray(marker_t, dtype=np.float64)
        self._markers.add(row_key(mt, self.now), mt, np.asarray(marker_p, dtype=np.float64))
        return self._marker_row(mt)

    def add_frame_row(
        self, frame_t: FloatArray, frame_p: FloatArray, frame_q: FloatArray
    ) -> list[Segment]:
        """One row of the marker poses (coordinate_frame.csv): (8,) times, (8, 3)
        translations [m], (8, 4) quaternions, NaN where a marker was not seen."""
        ft = np.asarray(frame_t, dtype=np.float64)
        arrays = (np.asarray(frame_p, dtype=np.float64), np.asarray(frame_q, dtype=np.float64))
        self._frames.add(row_key(ft, self.now), ft, *arrays)
        return self._marker_row(ft)

    def _marker_row(self, t: FloatArray) -> list[Segment]:
        seen = np.isfinite(t)
        if self._holdup is not None:
            for m in np.flatnonzero(seen):
                self._holdup.seen(int(m), float(t[m]))
        return self._advance(float(np.max(t[seen])) if seen.any() else self.now)

    # -- what is final ---------------------------------------------------------------------

    @property
    def segments(self) -> tuple[Segment, ...]:
        """The segments emitted so far (final: they never change)."""
        return tuple(self._emitted)

    def labels(self) -> Labels:
        """The emitted segments as labels."""
        return Labels(
            tuple(self._emitted),
            extra={"method": "hmm", "search": self.search, "online": True},
        )

    def finish(self) -> list[Segment]:
        """The recording has ended: the segments not emitted yet, the last one ending with
        it and the first following the emitted ones by the grammar (one sentence when the
        samples cannot be segmented)."""
        if self._finished:
            return []
        self._finished = True
        if not self._hand.key:
            raise HandlfdError("no hand sample was fed: there is nothing to segment.")
        if self._emitted and self._emitted[-1].end >= self._hand.key[-1]:
            return []
        found = self._update(strict=True)
        assert found is not None
        return self._emit(list(found), None)

    def recording(self, start: float = -np.inf) -> Recording:
        """The samples so far as a recording (rows in time order), from ``start`` [s] on (a
        marker row by its earliest observation)."""
        hand_t, kt, kp = self._hand.stacked(
            [(1,), (fmt.N_KEYPOINTS,), (fmt.N_KEYPOINTS, 3)], self._hand.first_at(start)
        )
        mt, mp = self._markers.stacked(
            [(fmt.N_MARKERS,), (fmt.N_MARKERS, 3)], self._markers.first_at(start)
        )
        ft, fp, fq = self._frames.stacked(
            [(fmt.N_MARKERS,), (fmt.N_MARKERS, 3), (fmt.N_MARKERS, 4)],
            self._frames.first_at(start),
        )
        return Recording(hand_t[:, 0], kt, kp, mt, mp, ft, fp, fq, meta=dict(self.meta))

    # -- the updates -------------------------------------------------------------------------

    @property
    def _cut(self) -> float | None:
        """The end of the last emitted segment [s] (None before the first)."""
        return self._emitted[-1].end if self._emitted else None

    def _pending_since(self) -> float:
        """Since when [s] the segments wait: the cut, or the first sample."""
        cut = self._cut
        return cut if cut is not None else self._hand.key[0]

    def _advance(self, t: float) -> list[Segment]:
        if self._finished:
            raise HandlfdError("the recording has finished: start a new OnlineSegmenter.")
        if np.isfinite(t):
            self.now = max(self.now, t)
        if not self._update_due():
            return []
        found = self._update(strict=False)
        self._due = self.now + self.update_s
        if found is None:
            return []
        previous, self._previous = self._previous, found
        settled, waits_for = self._settled(found, previous)
        if settled and len(settled) == len(found) - 1 and self._turn_cut_emitted(settled):
            self._looking_until = -np.inf
        new = self._emit(settled, found[len(settled)] if settled else None)
        if waits_for == "processing":  # no update before the marker or the hand is back
            blocked_by = self._unsettled.cause
            self._holdup = Holdup(blocked_by, self.now) if blocked_by is not None else None
            if blocked_by is None:  # a marker seen again lately: when the processing is done
                self._due = min(self._due, max(self._unsettled.done, self.now + 1e-6))
        elif waits_for is not None:  # look again when the next cut may be final
            self._due = min(self._due, max(waits_for, self.now + 1e-6))
        else:
            if self.now < self._looking_until:  # the hand turned: the cut shows soon
                self._due = min(self._due, self.now + self.confirm_s)
            hop_over = hop_over_at(found, self._glides, len(settled), self._hop)
            # A hop under way is none after LOCATE_HOP_S, but one measured to its climb's
            # top stays one past that time: then no look at once.
            if hop_over is not None and (hop_over > self.now or self._hop.end is None):
                self._due = min(self._due, max(hop_over, self.now + 1e-6))
        return new

    def _turn_cut_emitted(self, settled: list[Segment]) -> bool:
        """Whether the last of the segments just emitted ends after the turn before the
        hand's last one: at the cut that turn looks for, not at an older one let go now."""
        turns = self._watch.turns if self._watch is not None else []
        return len(turns) < 2 or settled[-1].end > turns[-2]

    def _update_due(self) -> bool:
        """Whether an update may find something new: it is time, there is a new hand sample
        (and enough of them), and what the cuts wait for has come (or they waited long)."""
        n = len(self._hand.key)
        if n < MIN_WINDOW_SAMPLES or n == self._hand_rows_then:
            return False
        if self._holdup is None:
            return self.now >= self._due
        if self._holdup.over(self.now):  # at once: the cuts waited for this
            return True
        return self.now >= self._due and self.now - self._pending_since() > self.max_pending_s

    def _window_start(self) -> float:
        """Where the next update's window starts [s]: ``window_s`` before the newest
        sample, or ``margin_s`` before the cut if that is earlier, and at least
        :data:`MIN_WINDOW_SAMPLES` hand samples before the newest (from the first sample
        before the first cut)."""
        keys = self._hand.key
        cut = self._cut
        if cut is None:
            return keys[0]
        enough = keys[max(0, len(keys) - MIN_WINDOW_SAMPLES)]
        return min(enough, cut - self.margin_s, self.now - self.window_s)

    def _update(self, *, strict: bool) -> tuple[Segment, ...] | None:
        """The window processed and segmented from the cut on (None while it cannot be,
        unless ``strict``: then the sentence why)."""
        from handlfd.segmentation.segmenter import glides

        window = self.recording(self._window_start())
        self.window_rows.append(
            window.n_hand_samples + window.marker_t.shape[0] + window.frame_t.shape[0]
        )
        self._hand_rows_then = len(self._hand.key)
        from threadpoolctl import ThreadpoolController, threadpool_limits

        # threadpool_limits finds the BLAS libraries anew each time (1.4 ms); a controller
        # keeps the ones it found, so it is made once an update has loaded them all.
        one = (
            threadpool_limits(limits=1, user_api="blas")
            if self._blas is None
            else self._blas.limit(limits=1, user_api="blas")
        )
        try:
            with one:
                demo = self._process(window)
                labels, demo = self._segment_from_cut(
                    demo, float(window.hand_t[-1]), open_end=not strict
                )
        except HandlfdError:
            if strict:
                raise
            self._holdup = None  # what the cuts waited for came: the clock again
            return None
        self.updates += 1
        if self._blas is None:
            self._blas = ThreadpoolController()
        self._glides = tuple(glides(demo, seg, MAY_GLIDE_M_S) for seg in labels.segments)
        self._worked = works_to_their_ends(demo, labels.segments, self.skill_config)
        self._hop = hop_under_way(demo, labels.segments)
        self._unsettled = unsettled_from(demo, window)
        if self._watch is not None:
            self._watch.frame(demo.T_ref_cam)
        self._holdup = None
        return labels.segments

    def _segment_from_cut(
        self, demo: Demonstration, t_end: float, *, open_end: bool
    ) -> tuple[Labels, Demonstration]:
        """The window's segments from the cut on, the first one following the last emitted
        one by the grammar, and the demonstration from there. It starts where the rise
        after the cut climbs (:meth:`_first_sample`), else at the cut itself."""
        from handlfd.segmentation.segmenter import SegmenterConfig, segment

        def from_sample(
            start: int, before: tuple[str, int | None] | None
        ) -> tuple[Labels, Demonstration]:
            part = _crop(demo, start) if start else demo
            labels = segment(
                part,
                self.templates,
                config=SegmenterConfig(search=self.search, open_end=open_end),
                skill_config=self.skill_config,
                t_end=t_end,
                before=before,
            )
            return labels, part

        if not self._emitted:
            return from_sample(0, None)
        last = self._emitted[-1]
        before = (str(last.skill), last.object)
        at_cut = int(np.searchsorted(demo.t, last.end - 1e-9))
        first = self._first_sample(demo, at_cut)
        if first != at_cut:
            try:
                return from_sample(first, before)
            except HandlfdError:  # no rise the grammar allows from there: from the cut
                pass
        return from_sample(at_cut, before)

    def _first_sample(self, demo: Demonstration, at_cut: int) -> int:
        """The sample the window's segmentation starts at: the cut's (``at_cut``), or, when
        the last emitted segment is an approach cut from the rise after it, where that rise
        climbs faster than ``snap_rise_speed``: the segmenter cut there, then moved the cut
        to where the climb starts (``snap_s``) and back to where the approach's work ended
        (``APPROACH_END_S``); the rise's tests (it climbs most of the time) start there."""
        from handlfd.segmentation.boundaries import APPROACH_END_S
        from handlfd.segmentation.segmenter import SegmenterConfig

        if not self._rise_next:
            return at_cut
        config = SegmenterConfig()
        reach = int(np.searchsorted(demo.t, demo.t[at_cut] + APPROACH_END_S + config.snap_s))
        vz = np.nan_to_num(demo.v_ref_tcp[at_cut:reach, 2])
        climbs = np.flatnonzero(vz > config.snap_rise_speed)
        return at_cut + int(climbs[0]) if climbs.size else at_cut

    def _settled(
        self, found: tuple[Segment, ...], previous: tuple[Segment, ...]
    ) -> tuple[list[Segment], float | Literal["processing"] | None]:
        """The segments of this update whose end cut is final (see the module's
        docstring), and when the next cut may be: a time [s], "processing" once the
        processing has settled there, None when there is no cut yet."""
        out: list[Segment] = []
        forced = self.now - self._pending_since() > self.max_pending_s
        for n, seg in enumerate(found[:-1]):  # the last segment's end is no cut
            old_at = max(seg.end + self.settle_s, self._hand_time_after(seg.end))
            if old_at > self.now:
                return out, old_at
            if forced and not out:
                out.append(seg)
                continue
            nxt, rises = found[n + 1], self._rises(found[n + 1])
            # The segment's skill depends on the next one's (the grammar): that one, too,
            # must lie before what the processing may still rewrite (from a lost marker's gap
            # for an approach cut at the climb's start, its work ended before: module doc).
            u, at_climb = self._unsettled, rises and not self._rises(seg) and not self._worked[n]
            if nxt.end > (u.lost if at_climb else u.horizon) and not self._rise_clear(seg, nxt):
                return out, "processing"
            if may_be_a_hop(found, self._glides, n, self._hop):
                return out, None
            if not rises and not self._rises(seg) and n + 2 == len(found):
                # An approach, then the window's last segment, an approach still under way:
                # the rest of the same approach may read as another until it is done (harsh
                # 12 Hz seed 610: a stack's descent onto cube 5 read as a pick up of it).
                return out, None
            stayed = any(
                abs(b.end - seg.end) <= self.tolerance_s
                and (b.skill, b.object) == (seg.skill, seg.object)
                and self._rises(previous[i + 1]) == rises
                for i, b in enumerate(previous[:-1])
            )
            if rises and previous and self._worked[n] and not stayed:  # ... or, under way,
                b = previous[-1]  # in the update before
                same = (b.skill, b.object) == (seg.skill, seg.object)
                stayed = same and abs(b.start - seg.start) <= self.tolerance_s
            if not stayed:  # seen once: look again soon
                return out, self.now + self.confirm_s
            out.append(seg)
        return out, None

    def _rise_clear(self, seg: Segment, nxt: Segment) -> bool:
        """Whether ``seg``, a rise followed by an approach ``nxt``, ends before what the
        processing may still rewrite, a marker's gap (not the hand's): the rise's skill and
        object follow from the emitted segment before it and its end from the TCP's climb,
        which no filling of the gap moves."""
        u = self._unsettled
        return u.cause != -1 and seg.end <= u.horizon and self._rises(seg) and not self._rises(nxt)

    def _rises(self, seg: Segment) -> bool:
        return self.skill_config.skills[str(seg.skill)].rises

    def _hand_time_after(self, t: float) -> float:
        """When the :data:`LOOKAHEAD_SAMPLES`-th hand sample after ``t`` came, or, not yet,
        when it will at the recent hand rate (the next update's time: at 4 Hz, waiting
        for the next tick of the clock instead held a cut 2 s longer)."""
        keys = self._hand.key
        i = bisect.bisect_right(keys, t) + LOOKAHEAD_SAMPLES - 1
        if i < len(keys):
            return keys[i]
        recent = keys[-min(len(keys), 8) :]
        dt = (recent[-1] - recent[0]) / (len(recent) - 1) if len(recent) > 1 else 0.0
        return keys[-1] + (i - len(keys) + 1) * dt

    def _emit(self, found: list[Segment], following: Segment | None) -> list[Segment]:
        """Emit ``found`` (segments of one update, after the cut), the first starting at
        the cut; ``following``: the segment after them there."""
        if found and following is not None:
            self._rise_next = self._rises(following) and not self._rises(found[-1])
        new = []
        for seg in found:
            start = self._cut if self._cut is not None else seg.start
            extra = {**seg.extra, "final_at": round(float(self.now), 6)}
            emitted = Segment(seg.skill, seg.object, start, seg.end, extra)
            self._emitted.append(emitted)
            new.append(emitted)
        return new


def replay(
    recording: Recording,
    segmenter: OnlineSegmenter,
    on_emit: Callable[[list[Segment]], None] | None = None,
) -> Labels:
    """A recording fed to ``segmenter`` row by row at its own time stamps (a marker row
    when its last block was seen), then finished; its final segments. ``on_emit`` gets
    every batch of segments as it is emitted. The recording's ``meta.json`` joins the
    segmenter's :attr:`~OnlineSegmenter.meta` (whose own entries stand)."""
    segmenter.meta = {**recording.meta, **segmenter.meta}
    events: list[tuple[float, int, int]] = []  # (arrival, stream, row)
    events += [(float(t), 0, i) for i, t in enumerate(recording.hand_t)]
    for stream, times in ((1, recording.marker_t), (2, recording.frame_t)):
        seen = np.isfinite(times)
        arrival = np.where(
            seen.any(axis=1), np.nanmax(np.where(seen, times, -np.inf), axis=1), -np.inf
        )
        events += [(float(a), stream, i) for i, a in enumerate(arrival)]
    events.sort(key=lambda e: (e[0], e[1], e[2]))
    r = recording
    for _, stream, i in events:
        if stream == 0:
            batch = segmenter.add_hand(r.hand_t[i], r.keypoints[i], r.keypoint_t[i])
        elif stream == 1:
            batch = segmenter.add_marker_row(r.marker_t[i], r.marker_p[i])
        else:
            batch = segmenter.add_frame_row(r.frame_t[i], r.frame_p[i], r.frame_q[i])
        if batch and on_emit is not None:
            on_emit(batch)
    batch = segmenter.finish()
    if batch and on_emit is not None:
        on_emit(batch)
    return segmenter.labels()
