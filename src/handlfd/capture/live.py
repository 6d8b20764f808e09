"""Segmentation while recording: each skill as soon as it is final.

A :class:`LiveSegmentation` is the ``on_sample`` of a recording (:mod:`handlfd.capture.record`):
every tracked frame's hand keypoints and marker poses go to an
:class:`~handlfd.segmentation.online.OnlineSegmenter` at the frame's time, each segment
that becomes final goes to ``on_segments`` at once, and :meth:`LiveSegmentation.finish`
emits the rest when the recording ends. The samples are fed as the recording folder
holds them (the same rows, rounded as the CSV files are written), so that the segments
are the ones ``handlfd segment REC --online`` finds on the written recording.

A failure of the segmentation never ends the recording: it stops feeding, keeps the
sentence why (:attr:`LiveSegmentation.failure`) and the recording goes on.

From a file the frames are segmented where they are tracked (each line in order); from
a camera (``threaded``) a worker thread segments them, so that no frame waits for it.
"""

from __future__ import annotations

import logging
import queue
import threading
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: The segments found while recording, beside the recording's files (labels schema, each
#: segment with ``final_at`` [s]: the recording time at which it was final).
LIVE_SEGMENTS = "segments.json"

#: ``on_segments(segments, now)``: the segments that just became final, and the recording
#: time [s] of the newest sample.
OnSegments = Callable[[list[Any], float], None]

log = logging.getLogger("handlfd.capture")


def _as_written(values: FloatArray, form: str) -> FloatArray:
    """``values`` as the CSV files hold them (written with ``form``), NaN kept."""
    flat = [float(form % v) for v in np.asarray(values, dtype=np.float64).ravel()]
    return np.array(flat).reshape(np.shape(values))


def frame_rows(
    t: float, keypoints: FloatArray, poses: dict[int, FloatArray]
) -> tuple[float, FloatArray, FloatArray, FloatArray, FloatArray]:
    """One frame as the rows the recording folder gets (rounded as written): the hand
    sample's time [s] and keypoints (21, 3) [m], and the marker row: times (8,) [s] (NaN:
    not seen), positions (8, 3) [m] and quaternions (8, 4) (x, y, z, w)."""
    from handlfd.capture.record import _marker_blocks
    from handlfd.recording import format as fmt

    frame_t, frame_p, frame_q = _marker_blocks(np.array([float(t)]), [poses])
    return (
        float(_as_written(np.array(t), fmt.TIME_FORMAT)),
        _as_written(keypoints, fmt.POSITION_FORMAT),
        _as_written(frame_t[0], fmt.TIME_FORMAT),
        _as_written(frame_p[0], fmt.POSITION_FORMAT),
        _as_written(frame_q[0], fmt.QUATERNION_FORMAT),
    )


class LiveSegmentation:
    """Feeds an online segmenter the frames of a recording as they are tracked.

    Parameters
    ----------
    on_segments : callable, optional
        ``on_segments(segments, now)``: the segments that just became final (in order)
        and the recording time [s] of the newest sample.
    threaded : bool
        Segment in a worker thread (a camera: the frames never wait); otherwise each
        frame is segmented as it is added.
    segmenter : OnlineSegmenter
        What segments the samples (the workflow's: ``handlfd.workflow.online_segmenter()``).
    """

    def __init__(
        self,
        segmenter: Any,
        on_segments: OnSegments | None = None,
        *,
        threaded: bool = False,
    ) -> None:
        self.segmenter = segmenter
        self.on_segments = on_segments
        #: Why the segmentation stopped (one sentence), None while it works.
        self.failure: str | None = None
        self.failed_at: float | None = None  # the recording time [s] of that
        self._stop = threading.Event()
        self._queue: queue.SimpleQueue[Any] | None = None
        self._thread: threading.Thread | None = None
        if threaded:
            self._queue = queue.SimpleQueue()
            self._thread = threading.Thread(
                target=self._work, name="handlfd-live-segmentation", daemon=True
            )
            self._thread.start()

    @property
    def segments(self) -> tuple[Any, ...]:
        """The segments final so far."""
        return tuple(self.segmenter.segments)

    def add(self, t: float, keypoints: FloatArray, poses: dict[int, FloatArray]) -> None:
        """One tracked frame (the ``on_sample`` of the recorders): its time [s], keypoints
        (21, 3) [m] in the camera frame (NaN: no hand), marker poses c_T_o by id."""
        if self._queue is not None:
            self._queue.put((float(t), np.array(keypoints, dtype=np.float64), dict(poses)))
        else:
            self._feed(float(t), keypoints, poses)

    def _work(self) -> None:
        assert self._queue is not None
        while not self._stop.is_set():
            item = self._queue.get()
            if item is None:
                return
            self._feed(*item)

    def _feed(self, t: float, keypoints: FloatArray, poses: dict[int, FloatArray]) -> None:
        if self.failure is not None or self._stop.is_set():
            return
        seg = self.segmenter
        try:
            ht, kp, mt, mp, mq = frame_rows(t, keypoints, poses)
            self._emit(seg.add_hand(ht, kp, np.full(len(kp), ht)))
            self._emit(seg.add_marker_row(mt, mp))
            self._emit(seg.add_frame_row(mt, mp, mq))
        except Exception as exc:  # the recording goes on without it
            self._fail(exc, t)

    def _emit(self, batch: list[Any]) -> None:
        if batch and self.on_segments is not None:
            self.on_segments(list(batch), float(self.segmenter.now))

    def _fail(self, exc: BaseException, t: float | None) -> None:
        from handlfd.errors import HandlfdError

        if isinstance(exc, HandlfdError):
            self.failure = str(exc).rstrip(".")
        else:
            log.error("the live segmentation failed:\n%s", traceback.format_exc())
            self.failure = f"internal error: {type(exc).__name__}: {exc}"
        self.failed_at = t

    def finish(self) -> Any:
        """The recording has ended: the rest is segmented and emitted; all its segments as
        labels, or None when the segmentation failed (see :attr:`failure`). Ctrl-C while
        the rest is segmented stops it (a failure too)."""
        try:
            if self._thread is not None:
                assert self._queue is not None
                self._queue.put(None)
                while self._thread.is_alive():
                    self._thread.join(timeout=0.1)
            if self.failure is not None:
                return None
            self._emit(self.segmenter.finish())
        except KeyboardInterrupt:
            self._stop.set()
            self.failure = "stopped by Ctrl-C before the end of the recording was segmented"
            return None
        except Exception as exc:
            self._fail(exc, float(self.segmenter.now))
            return None
        return self.segmenter.labels()

    def write(self, folder: Path, recording: str = "") -> Any:
        """:meth:`finish`, and the segments into ``folder/segments.json`` (labels schema,
        each with ``final_at``); the labels, or None when the segmentation failed (nothing
        is written then)."""
        from handlfd.recording import Labels, write_labels

        labels = self.finish()
        if labels is None:
            return None
        labels = Labels(labels.segments, recording, {**labels.extra, "live": True})
        write_labels(labels, Path(folder) / LIVE_SEGMENTS)
        return labels


__all__ = ["LIVE_SEGMENTS", "LiveSegmentation", "frame_rows"]
