"""Segmentation while the demonstration is recorded: each segment once it is final.

:class:`OnlineSegmenter` is fed the hand and marker samples as they arrive (any rate,
gaps, markers that arrive late). At most every ``update_s`` seconds of recording time it
processes the samples so far and segments them with the offline segmenter (the same
templates and grammar). A segment is final, and emitted, when the cut that ends it

- lies at least ``settle_s`` before the newest sample (the look-ahead the filters and
  the templates need to see what follows it), and
- has stayed put (within ``tolerance_s``, between the same skills) since the update
  before.

An emitted segment never changes: the next one starts where it ends, and a later update
that would have cut the past elsewhere only decides what comes after. ``finish()`` emits
the rest, the last segment ending with the recording. Each emitted segment carries
``final_at``: the recording time [s] of the newest sample when it was emitted.

The stage does not process a recording itself (processing -> mapping -> features is the
workflow's): it takes that chain as a callable, ``process(recording) -> Demonstration``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from handlfd.errors import HandlfdError
from handlfd.processing.pipeline import Demonstration
from handlfd.recording import Labels, Recording, Segment
from handlfd.recording import format as fmt
from handlfd.segmentation.templates import Templates
from handlfd.vocabulary import SkillConfig, default_skill_config

FloatArray = NDArray[np.float64]
Process = Callable[[Recording], Demonstration]


@dataclass
class _Rows:
    """The rows of one stream as they arrived: a time key per row and its arrays."""

    key: list[float] = field(default_factory=list)
    cols: list[list[FloatArray]] = field(default_factory=list)

    def add(self, key: float, *arrays: FloatArray) -> None:
        self.key.append(key)
        self.cols.append(list(arrays))

    def stacked(self, shapes: Sequence[tuple[int, ...]]) -> list[FloatArray]:
        """Each column stacked, the rows in time order (late rows where they belong)."""
        if not self.key:
            return [np.zeros((0, *s)) for s in shapes]
        order = np.argsort(np.asarray(self.key), kind="stable")
        return [np.stack([self.cols[i][c] for i in order]) for c in range(len(shapes))]


def _row_key(t: FloatArray, default: float) -> float:
    """Where a marker row belongs in time: its earliest observed block."""
    seen = t[np.isfinite(t)]
    return float(seen.min()) if seen.size else default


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
        Recording time [s] between two updates (processing + segmentation so far).
    settle_s : float
        A cut is final only this long [s] before the newest sample (the look-ahead).
    tolerance_s : float
        A cut has stayed put when two updates put it within this [s].
    """

    def __init__(
        self,
        process: Process,
        templates: Templates | None = None,
        *,
        update_s: float = 0.25,
        settle_s: float = 0.5,
        tolerance_s: float = 0.15,
        search: Literal["greedy", "optimal"] = "optimal",
        skill_config: SkillConfig | None = None,
    ) -> None:
        for name, value in (("update_s", update_s), ("settle_s", settle_s)):
            if not (np.isfinite(value) and value > 0):
                raise HandlfdError(f"{name} must be a positive number of seconds, got {value}.")
        if not (np.isfinite(tolerance_s) and tolerance_s >= 0):
            raise HandlfdError(f"tolerance_s must be 0 s or more, got {tolerance_s}.")
        from handlfd.segmentation.api import load_templates

        self._process = process
        self.templates = templates or load_templates(None)
        self.update_s, self.settle_s, self.tolerance_s = update_s, settle_s, tolerance_s
        self.search = search
        self.skill_config = skill_config or default_skill_config()
        self._hand, self._markers, self._frames = _Rows(), _Rows(), _Rows()
        self._emitted: list[Segment] = []
        self._previous: Labels | None = None  # the last update's segmentation
        self._last_update = -np.inf
        self.now = -np.inf  # the newest sample's time [s]
        self.updates = 0
        self._finished = False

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
        self._markers.add(_row_key(mt, self.now), mt, np.asarray(marker_p, dtype=np.float64))
        return self._advance(float(np.nanmax(mt)) if np.isfinite(mt).any() else self.now)

    def add_frame_row(
        self, frame_t: FloatArray, frame_p: FloatArray, frame_q: FloatArray
    ) -> list[Segment]:
        """One row of the marker poses (coordinate_frame.csv): (8,) times, (8, 3)
        translations [m], (8, 4) quaternions, NaN where a marker was not seen."""
        ft = np.asarray(frame_t, dtype=np.float64)
        arrays = (np.asarray(frame_p, dtype=np.float64), np.asarray(frame_q, dtype=np.float64))
        self._frames.add(_row_key(ft, self.now), ft, *arrays)
        return self._advance(float(np.nanmax(ft)) if np.isfinite(ft).any() else self.now)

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
        it (one sentence when the samples cannot be segmented)."""
        if self._finished:
            return []
        self._finished = True
        labels = self._segment_so_far(strict=True)
        assert labels is not None
        return self._emit(list(labels.segments), final=True)

    def recording(self) -> Recording:
        """The samples so far as a recording (rows in time order)."""
        hand_t, kt, kp = self._hand.stacked([(1,), (fmt.N_KEYPOINTS,), (fmt.N_KEYPOINTS, 3)])
        mt, mp = self._markers.stacked([(fmt.N_MARKERS,), (fmt.N_MARKERS, 3)])
        ft, fp, fq = self._frames.stacked(
            [(fmt.N_MARKERS,), (fmt.N_MARKERS, 3), (fmt.N_MARKERS, 4)]
        )
        return Recording(hand_t[:, 0], kt, kp, mt, mp, ft, fp, fq)

    # -- the updates -------------------------------------------------------------------------

    def _advance(self, t: float) -> list[Segment]:
        if self._finished:
            raise HandlfdError("the recording has finished: start a new OnlineSegmenter.")
        if np.isfinite(t):
            self.now = max(self.now, t)
        if self.now - self._last_update < self.update_s or len(self._hand.key) < 3:
            return []
        self._last_update = self.now
        labels = self._segment_so_far(strict=False)
        if labels is None:
            return []
        previous, self._previous = self._previous, labels
        if previous is None:
            return []
        return self._emit(self._settled(labels, previous), final=False)

    def _segment_so_far(self, *, strict: bool) -> Labels | None:
        """The samples so far processed and segmented (None while they cannot be, unless
        ``strict``: then the sentence why)."""
        from handlfd.segmentation.api import segment_demonstration

        try:
            demo = self._process(self.recording())
            labels = segment_demonstration(
                demo, templates=self.templates, search=self.search, skill_config=self.skill_config
            )
        except HandlfdError:
            if strict:
                raise
            return None
        self.updates += 1
        return labels

    def _settled(self, labels: Labels, previous: Labels) -> list[Segment]:
        """The segments of this update whose end cut is settled: far enough before the
        newest sample, and put there (between the same skills) by the update before."""
        before = list(previous.segments[:-1])  # the last segment's end is no cut
        out = []
        for n, seg in enumerate(labels.segments[:-1]):
            if seg.end > self.now - self.settle_s:
                break
            nxt = labels.segments[n + 1]
            stayed = any(
                abs(b.end - seg.end) <= self.tolerance_s
                and (b.skill, b.object) == (seg.skill, seg.object)
                and (previous.segments[i + 1].skill, previous.segments[i + 1].object)
                == (nxt.skill, nxt.object)
                for i, b in enumerate(before)
            )
            if not stayed:
                break
            out.append(seg)
        return out

    def _emit(self, found: list[Segment], *, final: bool) -> list[Segment]:
        """Emit the segments of ``found`` that end after the emitted ones, each starting
        where the one before it ends; stop at one the grammar does not allow there."""
        new = []
        for n, seg in enumerate(found):
            last = self._emitted[-1] if self._emitted else None
            # The rest of the recording is emitted at the end, whatever it is.
            tail = final and n == len(found) - 1 and (last is None or seg.end > last.end)
            if last is not None and not tail:
                if seg.end <= last.end + self.tolerance_s:
                    continue  # the emitted past (or its cut, moved a little)
                if (last.skill, last.object) == (seg.skill, seg.object):
                    continue  # the rest of an emitted segment, cut later this time
            allowed = self.skill_config.may_follow(last.skill if last else None, str(seg.skill))
            if not (allowed or final):
                break
            start = seg.start if last is None else last.end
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
    every batch of segments as it is emitted."""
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
