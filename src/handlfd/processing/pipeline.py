"""The processing stage's steps as functions of arrays, and the :class:`Demonstration`.

Steps (thesis 3.4-3.6): robust reference frame from marker 0
(:func:`~handlfd.processing.reference.estimate_reference`) -> hand keypoints cleaned of
deformations, transformed and smoothed onto a uniform time base (:func:`uniform_time_base`,
:func:`~handlfd.processing.hand.smooth_hand`) -> [TCP pose and aperture: mapping] ->
objects repaired (outliers, rests, lost markers), given the TCP (:func:`track_objects`)
-> [hand pose in every object's frame: mapping; features] -> :func:`processing_report`.
:func:`handlfd.workflow.process` chains them into a :class:`Processed`.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from handlfd.errors import HandlfdError
from handlfd.processing.config import ProcessingConfig
from handlfd.processing.hand import HandTrack
from handlfd.processing.objects import (
    SOURCE_HAND,
    SOURCE_MISSING,
    SOURCE_RESTING,
    ObjectTrack,
    process_object,
)
from handlfd.processing.reference import ReferenceEstimate
from handlfd.recording import Recording
from handlfd.recording.csvtable import write_npz_atomic
from handlfd.recording.summary import seen_share

FloatArray = NDArray[np.float64]

DEMONSTRATION_FILE = "demonstration.npz"
#: The processing report beside it in a run folder.
PROCESSING_FILE = "processing.json"


@dataclass(frozen=True)
class Demonstration:
    """A processed demonstration on a uniform time base, in the reference frame.

    Attributes
    ----------
    t : ndarray, shape (T,)
        Time [s] on the hand stream's clock, uniform.
    p_ref_tcp : ndarray, shape (T, 3)
        TCP position [m].
    q_ref_tcp : ndarray, shape (T, 4)
        TCP orientation, unit quaternion (x, y, z, w), sign-continuous.
    euler_ref_tcp : ndarray, shape (T, 3)
        TCP Euler angles [rad], R = Rx(a) Ry(b) Rz(c) (thesis eq. 3.12), unwrapped.
    v_ref_tcp, a_ref_tcp : ndarray, shape (T, 3)
        TCP velocity [m/s] and acceleration [m/s^2] from the smooth fit.
    aperture : ndarray, shape (T,)
        |index tip - thumb tip| [m].
    grip_closed : ndarray, shape (T,)
        Fingers closed (True) or open, with hysteresis.
    hand_valid : ndarray, shape (T,)
        False inside hand gaps too long to fill (then the TCP is NaN).
    keypoints_ref : ndarray, shape (T, 21, 3)
        Smoothed hand keypoints [m].
    hand_fast : ndarray, shape (T, 3)
        The whole hand's motion faster than the smoothing keeps [m] (a shaken hand, and
        noise; :func:`~handlfd.processing.hand.fast_motion`); NaN where not known.
    object_ids : ndarray, shape (K,)
        Marker ids of the objects.
    p_ref_obj : ndarray, shape (T, K, 3)
        Object (marker) positions [m].
    q_ref_obj : ndarray, shape (T, K, 4)
        Object orientations (x, y, z, w).
    obj_observed : ndarray, shape (T, K)
        A real observation of the object lies within ``align_gap_s``.
    obj_source : ndarray, shape (T, K)
        0 smoothed observations, 1 resting (robust average), 2 carried by the
        hand (marker lost), 3 missing.
    p_obj_tcp, q_obj_tcp : ndarray, shapes (T, K, 3), (T, K, 4)
        TCP pose in each object's frame (o_T_h, thesis eq. 3.6).
    features : ndarray, shape (T, F)
        Features (see :mod:`handlfd.features`), named by ``feature_names``.
    feature_names : ndarray, shape (F,)
    target_object : ndarray, shape (T,)
        The object each row of ``features`` refers to.
    obj_speed, proximity, obj_height : ndarray, shape (T, K)
        Per-object features [m/s], [m], [m].
    tcp_in_obj : ndarray, shape (T, K, 3)
        TCP in each object's gravity-aligned frame [m].
    T_ref_cam : ndarray, shape (4, 4)
        The estimated camera pose.
    t_end : float
        The recording's last hand sample [s], where its last segment ends (the uniform time
        base may stop a fraction of a sample before it); NaN when not known.
    """

    t: FloatArray
    p_ref_tcp: FloatArray
    q_ref_tcp: FloatArray
    euler_ref_tcp: FloatArray
    v_ref_tcp: FloatArray
    a_ref_tcp: FloatArray
    aperture: FloatArray
    grip_closed: NDArray[np.bool_]
    hand_valid: NDArray[np.bool_]
    keypoints_ref: FloatArray
    hand_fast: FloatArray
    object_ids: NDArray[np.int64]
    p_ref_obj: FloatArray
    q_ref_obj: FloatArray
    obj_observed: NDArray[np.bool_]
    obj_source: NDArray[np.int8]
    p_obj_tcp: FloatArray
    q_obj_tcp: FloatArray
    features: FloatArray
    feature_names: NDArray[np.str_]
    target_object: NDArray[np.int64]
    obj_speed: FloatArray
    proximity: FloatArray
    obj_height: FloatArray
    tcp_in_obj: FloatArray
    T_ref_cam: FloatArray
    t_end: float = float("nan")

    def __post_init__(self) -> None:
        T = self.t.shape[0]
        K = self.object_ids.shape[0]
        F = self.feature_names.shape[0]
        shapes = {
            "p_ref_tcp": (T, 3), "q_ref_tcp": (T, 4), "euler_ref_tcp": (T, 3),
            "v_ref_tcp": (T, 3), "a_ref_tcp": (T, 3), "aperture": (T,), "grip_closed": (T,),
            "hand_valid": (T,), "keypoints_ref": (T, 21, 3), "hand_fast": (T, 3),
            "p_ref_obj": (T, K, 3), "q_ref_obj": (T, K, 4), "obj_observed": (T, K),
            "obj_source": (T, K), "p_obj_tcp": (T, K, 3), "q_obj_tcp": (T, K, 4),
            "features": (T, F), "target_object": (T,), "obj_speed": (T, K), "proximity": (T, K),
            "obj_height": (T, K), "tcp_in_obj": (T, K, 3), "T_ref_cam": (4, 4),
        }  # fmt: skip
        for name, shape in shapes.items():
            if getattr(self, name).shape != shape:
                raise ValueError(
                    f"Demonstration.{name} has shape {getattr(self, name).shape}, expected {shape}"
                )

    @property
    def end(self) -> float | None:
        """:attr:`t_end`, or None when not known."""
        return float(self.t_end) if np.isfinite(self.t_end) else None

    @property
    def rate_hz(self) -> float:
        return float(1.0 / (self.t[1] - self.t[0])) if self.t.size > 1 else 0.0

    def feature(self, name: str) -> FloatArray:
        """One feature column by name."""
        names = list(self.feature_names)
        if name not in names:
            raise KeyError(f"no feature {name!r}; features are {', '.join(names)}")
        return self.features[:, names.index(name)]

    def object_index(self, marker: int) -> int:
        ids = [int(i) for i in self.object_ids]
        if marker not in ids:
            raise HandlfdError(f"object {marker} is not in this demonstration (objects: {ids}).")
        return ids.index(marker)

    def save(self, path: str | Path) -> None:
        """Write as ``.npz`` atomically (plain arrays, no pickles; not compressed: 2.2 MB
        for a minute at 30 Hz, 1.6 MB compressed, in a fiftieth of the time)."""
        arrays = {f.name: getattr(self, f.name) for f in fields(self)}
        write_npz_atomic(Path(path), arrays, compress=False)

    @classmethod
    def load(cls, path: str | Path) -> Demonstration:
        path = Path(path)
        if not path.is_file():
            raise HandlfdError(f"{path} does not exist; run `handlfd process` first.")
        with np.load(path, allow_pickle=False) as data:
            missing = [f.name for f in fields(cls) if f.name not in data and f.name not in _LATER]
            if missing:
                raise HandlfdError(
                    f"{path} lacks {', '.join(missing)}; process the recording again."
                )
            values = {f.name: data[f.name] for f in fields(cls) if f.name in data}
            if "t_end" in values:
                values["t_end"] = float(values["t_end"])
            if "hand_fast" not in values:  # processed before it was kept: not known
                values["hand_fast"] = np.full((values["t"].shape[0], 3), np.nan)
            return cls(**values)


#: Fields a demonstration.npz written by an older handlfd may lack (read as not known).
_LATER = ("t_end", "hand_fast")


@dataclass(frozen=True)
class Processed:
    """The result of :func:`handlfd.workflow.process`: the demonstration, a report, and raw
    views for plots."""

    demonstration: Demonstration
    report: dict[str, Any]
    reference: ReferenceEstimate
    objects: tuple[ObjectTrack, ...]
    raw_tcp_cam: FloatArray  # (N, 3) TCP from raw keypoints, camera frame
    raw_tcp_ref: FloatArray  # (N, 3) the same in the reference frame
    raw_euler: FloatArray  # (N, 3) Euler angles of the raw hand frame (before filtering)
    raw_t: FloatArray  # (N,) hand stamps

    def save(self, folder: Path) -> None:
        """The demonstration (:data:`DEMONSTRATION_FILE`) and the report
        (:data:`PROCESSING_FILE`) into the run folder ``folder``."""
        import json

        self.demonstration.save(folder / DEMONSTRATION_FILE)
        (folder / PROCESSING_FILE).write_text(json.dumps(self.report, indent=2) + "\n")


def uniform_time_base(t_first: float, t_last: float, rate_hz: float) -> FloatArray:
    """Uniform times [s] from the first to (about) the last hand sample."""
    if rate_hz <= 0:
        raise HandlfdError(f"the output rate must be positive, got {rate_hz} Hz.")
    n = int(np.floor((t_last - t_first) * rate_hz + 1e-9)) + 1
    if n < 3:
        raise HandlfdError(
            f"the hand stream spans {t_last - t_first:.3f} s, too short for a {rate_hz} Hz "
            "time base; record a longer demonstration."
        )
    return t_first + np.arange(n) / rate_hz


@dataclass(frozen=True)
class ObjectTracks:
    """Every object of a recording on the output time base, stacked (K objects)."""

    tracks: tuple[ObjectTrack, ...]
    object_ids: NDArray[np.int64]  # (K,) marker ids
    p: FloatArray  # (T, K, 3) positions [m]
    q: FloatArray  # (T, K, 4) orientations (x, y, z, w)
    observed: NDArray[np.bool_]  # (T, K) a real observation within align_gap_s
    source: NDArray[np.int8]  # (T, K) SOURCE_* per sample


def track_objects(
    rec: Recording,
    T_ref_cam: FloatArray,
    grid: FloatArray,
    p_tcp: FloatArray,
    R_tcp: FloatArray,
    config: ProcessingConfig,
    *,
    aperture: FloatArray | None = None,
) -> ObjectTracks:
    """Every object of ``rec`` tracked on ``grid`` (:func:`process_object`), given the TCP
    positions (T, 3) [m] and rotations (T, 3, 3) there in the reference frame, and the
    fingers' aperture (T,) [m] when known."""
    tracks = tuple(
        process_object(rec, m, T_ref_cam, grid, p_tcp, R_tcp, config, aperture=aperture)
        for m in rec.object_ids
    )
    object_ids = np.array([tr.marker for tr in tracks], dtype=np.int64)
    K = len(tracks)
    p_obj = np.stack([tr.p for tr in tracks], axis=1) if K else np.zeros((grid.size, 0, 3))
    q_obj = np.stack([tr.q for tr in tracks], axis=1) if K else np.zeros((grid.size, 0, 4))
    observed = (
        np.stack([tr.observed for tr in tracks], axis=1) if K else np.zeros((grid.size, 0), bool)
    )
    source = (
        np.stack([tr.source for tr in tracks], axis=1) if K else np.zeros((grid.size, 0), np.int8)
    )
    return ObjectTracks(tracks, object_ids, p_obj, q_obj, observed, source)


def processing_report(
    rec: Recording,
    config: ProcessingConfig,
    grid: FloatArray,
    ref: ReferenceEstimate,
    hand: HandTrack,
    tracks: tuple[ObjectTrack, ...],
    feature_units: dict[str, str],
) -> dict[str, Any]:
    """The report of a processing run (``processing.json``): configuration, time base,
    reference frame, hand and object repairs, and the features' units (by name)."""
    dt = 1.0 / config.rate_hz
    return {
        "schema": "handlfd.processing/1",
        "source": rec.source,
        "config": config.as_dict(),
        "time_base": {
            "start_s": float(grid[0]),
            "end_s": float(grid[-1]),
            "rate_hz": config.rate_hz,
            "samples": int(grid.size),
        },
        "reference": ref.as_dict(),
        "hand": {
            "samples": rec.n_hand_samples,
            "keypoints_not_estimated": hand.missing,
            "deformations_removed": hand.removed_deformations,
            "outliers_rejected": hand.removed_outliers,
            "longest_gap_s": hand.longest_gap_s,
            "unfilled_s": hand.unfilled_s,
        },
        "objects": {
            str(tr.marker): {
                "observations": tr.n_observations,
                "position_outliers": tr.n_position_outliers,
                "orientation_outliers": tr.n_orientation_outliers,
                "longest_gap_s": tr.longest_gap_s,
                "seen_share": seen_share(rec, tr.marker),
                "resting_share": float(np.mean(tr.source == SOURCE_RESTING)),
                "filled_from_hand_s": float(np.sum(tr.source == SOURCE_HAND) * dt),
                "missing_s": float(np.sum(tr.source == SOURCE_MISSING) * dt),
            }
            for tr in tracks
        },
        "features": feature_units,
        "repairs_while_reading": rec.repairs.as_dict(),
    }
