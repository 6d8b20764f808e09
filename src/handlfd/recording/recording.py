"""The :class:`Recording` dataclass and the reader/writer of the recording folder.

Streams stay as recorded (camera frame, each block with its own time stamp);
missing observations are NaN plus a mask, never zeros. Tracker glitches that
real recordings contain are repaired into missing observations and counted
in :class:`Repairs`; malformed files raise :class:`RecordingError`.
"""

from __future__ import annotations

import json
from collections.abc import Collection, Mapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from handlfd.errors import RecordingError
from handlfd.geometry import QUAT_MIN_NORM
from handlfd.recording import format as fmt
from handlfd.recording.csvtable import Table, read_table, write_table, write_text_atomic
from handlfd.recording.labels import Labels, read_labels, write_labels

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class Repairs:
    """Tracker glitches turned into missing observations while reading (counts)."""

    zero_norm_quaternions: int = 0
    """Observed pose blocks with a zero-norm quaternion (thesis 3.3 deleted them by hand)."""
    origin_keypoints: int = 0
    """Hand keypoints exactly at the camera origin (0, 0, 0)."""
    origin_markers: int = 0
    """Observed marker blocks whose position was exactly (0, 0, 0)."""
    nonfinite_keypoints: int = 0
    """Hand keypoints with an infinite coordinate."""
    nonfinite_marker_blocks: int = 0
    """Marker blocks with a NaN or infinite value (time, position or quaternion)."""
    hand_rows_without_time: int = 0
    """Hand rows in which no block carried a valid time stamp (dropped)."""
    header_rows: int = 0
    """Header rows skipped (0 to 3, one per file)."""

    def total(self) -> int:
        return sum(getattr(self, f.name) for f in fields(self) if f.name != "header_rows")

    def as_dict(self) -> dict[str, int]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True)
class Recording:
    """One demonstration as recorded, in the camera frame.

    Attributes
    ----------
    hand_t : ndarray, shape (N,)
        Time [s] of each hand sample (median of its blocks' time stamps),
        non-decreasing.
    keypoint_t : ndarray, shape (N, 21)
        Each keypoint block's own time stamp [s]; NaN where the block was a
        zero block.
    keypoints : ndarray, shape (N, 21, 3)
        Hand keypoints [m] in the camera frame, MediaPipe order; NaN where
        not estimated.
    marker_t : ndarray, shape (M, 8)
        Time stamps [s] of ``object_trajectory.csv`` blocks; NaN = unobserved.
    marker_p : ndarray, shape (M, 8, 3)
        Marker centres [m] in the camera frame; NaN = unobserved.
    frame_t : ndarray, shape (P, 8)
        Time stamps [s] of ``coordinate_frame.csv`` blocks; NaN = unobserved.
    frame_p : ndarray, shape (P, 8, 3)
        Translation of c_T_o [m] per marker; NaN = unobserved.
    frame_q : ndarray, shape (P, 8, 4)
        Unit quaternion (x, y, z, w) of c_T_o; NaN = unobserved.
    labels : Labels or None
        Segments from ``labels.json`` when present.
    meta : dict
        ``meta.json`` (free-form provenance).
    repairs : Repairs
        Glitches turned into missing observations while reading.
    source : str or None
        Folder the recording was read from.
    """

    hand_t: FloatArray
    keypoint_t: FloatArray
    keypoints: FloatArray
    marker_t: FloatArray
    marker_p: FloatArray
    frame_t: FloatArray
    frame_p: FloatArray
    frame_q: FloatArray
    labels: Labels | None = None
    meta: Mapping[str, Any] = field(default_factory=dict)
    repairs: Repairs = field(default_factory=Repairs)
    source: str | None = None

    def __post_init__(self) -> None:
        n = self.hand_t.shape[0]
        m = self.marker_t.shape[0]
        p = self.frame_t.shape[0]
        expected = {
            "hand_t": (n,),
            "keypoint_t": (n, fmt.N_KEYPOINTS),
            "keypoints": (n, fmt.N_KEYPOINTS, 3),
            "marker_t": (m, fmt.N_MARKERS),
            "marker_p": (m, fmt.N_MARKERS, 3),
            "frame_t": (p, fmt.N_MARKERS),
            "frame_p": (p, fmt.N_MARKERS, 3),
            "frame_q": (p, fmt.N_MARKERS, 4),
        }
        for name, shape in expected.items():
            arr = getattr(self, name)
            if arr.shape != shape:
                raise ValueError(f"Recording.{name} has shape {arr.shape}, expected {shape}")

    # -- masks -------------------------------------------------------------
    @property
    def keypoint_observed(self) -> BoolArray:
        """(N, 21) True where a keypoint was estimated."""
        return np.all(np.isfinite(self.keypoints), axis=-1)

    @property
    def marker_seen(self) -> BoolArray:
        """(M, 8) True where ``object_trajectory.csv`` observed the marker."""
        return np.isfinite(self.marker_t)

    @property
    def frame_seen(self) -> BoolArray:
        """(P, 8) True where ``coordinate_frame.csv`` observed the marker pose."""
        return np.isfinite(self.frame_t)

    @property
    def n_hand_samples(self) -> int:
        return int(self.hand_t.shape[0])

    @property
    def object_ids(self) -> tuple[int, ...]:
        """Object markers (1..7) observed at least once in either marker file."""
        seen = self.frame_seen.any(axis=0) | self.marker_seen.any(axis=0)
        return tuple(int(i) for i in fmt.OBJECT_MARKERS if seen[i])

    @property
    def duration(self) -> float:
        """Span [s] of all time stamps of the recording."""
        stamps = [self.hand_t, self.marker_t[self.marker_seen], self.frame_t[self.frame_seen]]
        stamps = [s for s in stamps if s.size]
        if not stamps:
            return 0.0
        return float(max(s.max() for s in stamps) - min(s.min() for s in stamps))


# ----------------------------------------------------------------------------
# reading


def nanmedian_rows(x: FloatArray) -> FloatArray:
    """The median of each row's non-NaN values (n, k) -> (n,), NaN for a row without one.

    ``np.nanmedian(x, axis=1)`` to the bit (the mean of the two middle values of an even
    count, as it takes them), without the masked arrays numpy's own takes for short rows
    (an import of ``numpy.ma``) and without its warning for an all-NaN row.
    """
    s = np.sort(x, axis=1)  # NaN last
    n = np.count_nonzero(~np.isnan(x), axis=1)
    half = n // 2
    rows = np.arange(x.shape[0])
    low = s[rows, np.maximum(np.where(n % 2 == 1, half, half - 1), 0)]
    high = s[rows, np.minimum(half, max(x.shape[1] - 1, 0))]
    out = (low + high) / 2.0
    out[n == 0] = np.nan
    return out


def _hand_what() -> str:
    return "21 blocks x 5: t, k, x, y, z"


def _check_nondecreasing(t: FloatArray, lines: NDArray[np.int64], file: str, label: str) -> None:
    """Raise if the finite values of ``t`` (rows) ever decrease."""
    idx = np.flatnonzero(np.isfinite(t))
    if idx.size < 2:
        return
    d = np.diff(t[idx])
    bad = np.flatnonzero(d < 0)
    if bad.size:
        i0, i1 = idx[bad[0]], idx[bad[0] + 1]
        raise RecordingError(
            f"{file} line {lines[i1]}: the time stamp of {label} goes back from "
            f"{t[i0]:.6g} s (line {lines[i0]}) to {t[i1]:.6g} s; time stamps must be "
            "non-decreasing: sort the rows by time or export the file again."
        )


def _check_ids(
    ids: FloatArray, observed: BoolArray, lines: NDArray[np.int64], file: str, unit: str
) -> None:
    """The id column of every observed block k must say k."""
    n_blocks = ids.shape[1]
    expected = np.broadcast_to(np.arange(n_blocks, dtype=np.float64), ids.shape)
    bad = observed & (ids != expected)
    if np.any(bad):
        r, k = np.argwhere(bad)[0]
        raise RecordingError(
            f"{file} line {lines[r]}: block {k} says {unit} {ids[r, k]:g} but block {k} must "
            f"hold {unit} {k}; the columns are shifted or the blocks are out of order — "
            f"export the file again in the recording format ({fmt.SEE_FORMAT})."
        )


def _parse_hand(table: Table, repairs: dict[str, int]) -> tuple[FloatArray, FloatArray, FloatArray]:
    v = table.values.reshape(-1, fmt.N_KEYPOINTS, fmt.HAND_BLOCK)
    t = v[..., 0].copy()
    ids = v[..., 1]
    xyz = v[..., 2:5].copy()
    zero_block = np.all(v == 0.0, axis=-1)
    with np.errstate(invalid="ignore"):
        finite_t = np.isfinite(t)
    observed = ~zero_block & finite_t
    _check_ids(ids, observed, table.line_numbers, fmt.HAND_FILE, "keypoint")
    t[~observed] = np.nan
    # Glitches: infinite coordinates, keypoint at exactly the origin.
    inf_kp = observed & np.any(np.isinf(xyz), axis=-1)
    repairs["nonfinite_keypoints"] += int(inf_kp.sum())
    origin = observed & np.all(xyz == 0.0, axis=-1)
    repairs["origin_keypoints"] += int(origin.sum())
    xyz[~observed | inf_kp | origin] = np.nan
    # A row no keypoint was seen in has no time: dropped below.
    row_t = nanmedian_rows(np.where(observed, t, np.nan)) if t.size else t[:, 0]
    keep = np.isfinite(row_t)
    repairs["hand_rows_without_time"] += int((~keep).sum())
    lines = table.line_numbers[keep]
    row_t, t, xyz = row_t[keep], t[keep], xyz[keep]
    _check_nondecreasing(row_t, lines, fmt.HAND_FILE, "the hand sample")
    for k in range(fmt.N_KEYPOINTS):
        _check_nondecreasing(
            t[:, k], lines, fmt.HAND_FILE, f"keypoint {k} ({fmt.KEYPOINT_NAMES[k]})"
        )
    return row_t, t, xyz


def _parse_markers(table: Table, repairs: dict[str, int]) -> tuple[FloatArray, FloatArray]:
    v = table.values.reshape(-1, fmt.N_MARKERS, fmt.OBJECT_BLOCK)
    zero_block = np.all(v == 0.0, axis=-1)
    nonfinite = ~zero_block & ~np.all(np.isfinite(v), axis=-1)
    repairs["nonfinite_marker_blocks"] += int(nonfinite.sum())
    observed = ~zero_block & ~nonfinite
    _check_ids(v[..., 1], observed, table.line_numbers, fmt.OBJECT_FILE, "marker")
    p = v[..., 2:5].copy()
    origin = observed & np.all(p == 0.0, axis=-1)
    repairs["origin_markers"] += int(origin.sum())
    observed &= ~origin
    t = np.where(observed, v[..., 0], np.nan)
    p[~observed] = np.nan
    for m in range(fmt.N_MARKERS):
        _check_nondecreasing(t[:, m], table.line_numbers, fmt.OBJECT_FILE, f"marker {m}")
    return t, p


def _parse_frames(
    table: Table, repairs: dict[str, int]
) -> tuple[FloatArray, FloatArray, FloatArray]:
    v = table.values.reshape(-1, fmt.N_MARKERS, fmt.FRAME_BLOCK)
    zero_block = np.all(v == 0.0, axis=-1)
    nonfinite = ~zero_block & ~np.all(np.isfinite(v), axis=-1)
    repairs["nonfinite_marker_blocks"] += int(nonfinite.sum())
    observed = ~zero_block & ~nonfinite
    p = v[..., 1:4].copy()
    q = v[..., 4:8].copy()
    with np.errstate(invalid="ignore", over="ignore"):
        norm = np.linalg.norm(q, axis=-1)
    zero_q = observed & ~(norm > QUAT_MIN_NORM)
    repairs["zero_norm_quaternions"] += int(zero_q.sum())
    observed &= ~zero_q
    origin = observed & np.all(p == 0.0, axis=-1)
    repairs["origin_markers"] += int(origin.sum())
    observed &= ~origin
    t = np.where(observed, v[..., 0], np.nan)
    p[~observed] = np.nan
    with np.errstate(invalid="ignore", divide="ignore"):
        q = q / norm[..., None]
    q[~observed] = np.nan
    for m in range(fmt.N_MARKERS):
        _check_nondecreasing(t[:, m], table.line_numbers, fmt.FRAME_FILE, f"marker {m}")
    return t, p, q


AxisRemap = Literal["thesis"] | FloatArray | None


def _remap_matrix(axis_remap: AxisRemap) -> FloatArray | None:
    if axis_remap is None:
        return None
    if isinstance(axis_remap, str):
        if axis_remap != "thesis":
            raise RecordingError(
                f"unknown axis remap {axis_remap!r}; use 'thesis' or a 3x3 matrix."
            )
        return fmt.THESIS_AXIS_REMAP
    M = np.asarray(axis_remap, dtype=np.float64)
    if M.shape != (3, 3) or not np.allclose(M @ M.T, np.eye(3), atol=1e-9):
        raise RecordingError(
            "the axis remap must be a 3x3 orthonormal matrix (each row a unit axis)."
        )
    return M


def read_recording(
    folder: str | Path,
    *,
    axis_remap: AxisRemap = None,
    known_skills: Collection[str] | None = None,
    read_labels_file: bool = True,
) -> Recording:
    """Read a recording folder (three CSVs, optional ``labels.json``/``meta.json``).

    Parameters
    ----------
    folder : path
        The recording folder.
    axis_remap : "thesis", ndarray shape (3, 3), or None
        Change of camera axes applied to every position and pose while
        reading, ``p' = M p``; ``"thesis"`` is eq. 3.1, (e_x, e_y, e_z) ->
        (e_z, e_y, -e_x). For a reflection (det -1, a left-handed tracker)
        rotations become ``M R M^T`` so that they stay proper.
    known_skills : collection of str, optional
        Skill names ``labels.json`` may use (default: the seven skills).
    read_labels_file : bool
        Read and check ``labels.json`` when present.

    Raises
    ------
    RecordingError
        With one sentence naming the file, line and column and the fix.
    """
    folder = Path(folder)
    if not folder.exists():
        raise RecordingError(f"recording folder {folder} does not exist; check the path.")
    if not folder.is_dir():
        raise RecordingError(
            f"{folder} is a file, not a recording folder; pass the folder that holds "
            "hand_trajectory.csv, object_trajectory.csv and coordinate_frame.csv."
        )
    repairs = {f.name: 0 for f in fields(Repairs)}
    hand_table, obj_table, frame_table = _read_tables(folder)
    repairs["header_rows"] = sum(t.header_skipped for t in (hand_table, obj_table, frame_table))
    hand_t, keypoint_t, keypoints = _parse_hand(hand_table, repairs)
    marker_t, marker_p = _parse_markers(obj_table, repairs)
    frame_t, frame_p, frame_q = _parse_frames(frame_table, repairs)

    M = _remap_matrix(axis_remap)
    if M is not None:
        keypoints, marker_p, frame_p, frame_q = _remapped(
            M, keypoints, marker_p, frame_p, frame_t, frame_q
        )
    meta = _read_meta(folder / fmt.META_FILE)
    labels = None
    labels_path = folder / fmt.LABELS_FILE
    if read_labels_file and labels_path.is_file():
        labels = read_labels(labels_path, known_skills=known_skills)
        if hand_t.size:
            labels.check_covers(float(hand_t[0]), float(hand_t[-1]), source=str(labels_path))

    return Recording(
        hand_t=hand_t,
        keypoint_t=keypoint_t,
        keypoints=keypoints,
        marker_t=marker_t,
        marker_p=marker_p,
        frame_t=frame_t,
        frame_p=frame_p,
        frame_q=frame_q,
        labels=labels,
        meta=meta,
        repairs=Repairs(**repairs),
        source=str(folder),
    )


def _read_tables(folder: Path) -> tuple[Table, Table, Table]:
    """The hand, object and coordinate-frame tables of a recording folder, read and checked
    against their columns."""
    hand_table = read_table(
        folder / fmt.HAND_FILE,
        fmt.HAND_COLUMNS,
        lambda c: fmt.describe_column(fmt.HAND_FILE, c),
        what=_hand_what(),
    )
    obj_table = read_table(
        folder / fmt.OBJECT_FILE,
        fmt.OBJECT_COLUMNS,
        lambda c: fmt.describe_column(fmt.OBJECT_FILE, c),
        what="8 blocks x 5: t, m, x, y, z",
    )
    frame_table = read_table(
        folder / fmt.FRAME_FILE,
        fmt.FRAME_COLUMNS,
        lambda c: fmt.describe_column(fmt.FRAME_FILE, c),
        what="8 blocks x 8: t, tx, ty, tz, qx, qy, qz, qw",
    )
    return hand_table, obj_table, frame_table


def _remapped(
    M: FloatArray,
    keypoints: FloatArray,
    marker_p: FloatArray,
    frame_p: FloatArray,
    frame_t: FloatArray,
    frame_q: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Keypoints, marker positions, frame positions and frame quaternions in the axes of
    ``M`` (``p' = M p``); a reflection turns rotations into ``M R M^T`` so they stay proper."""
    keypoints = keypoints @ M.T
    marker_p = marker_p @ M.T
    frame_p = frame_p @ M.T
    from handlfd.geometry import matrix_from_quat, quat_from_matrix

    seen = np.isfinite(frame_t)
    if np.any(seen):
        R = matrix_from_quat(frame_q[seen])
        R = M @ R if np.linalg.det(M) > 0 else M @ R @ M.T
        frame_q = frame_q.copy()
        frame_q[seen] = quat_from_matrix(R)
    return keypoints, marker_p, frame_p, frame_q


def _read_meta(meta_path: Path) -> dict[str, Any]:
    """The JSON object of the optional ``meta.json`` ({} without the file)."""
    if not meta_path.is_file():
        return {}
    try:
        loaded = json.loads(meta_path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise RecordingError(
            f"{meta_path} is not valid JSON ({exc}); fix it or delete it (it is optional)."
        ) from None
    if not isinstance(loaded, dict):
        raise RecordingError(
            f"{meta_path} must hold a JSON object; fix it or delete it (it is optional)."
        )
    return loaded


# ----------------------------------------------------------------------------
# checking


def recording_problems(
    rec: Recording, *, min_hand_samples: int = fmt.MIN_HAND_SAMPLES
) -> list[str]:
    """Reasons a readable recording cannot be processed (empty list: usable).

    Each reason is one sentence with the fix.
    """
    problems: list[str] = []
    usable = np.all(rec.keypoint_observed[:, fmt.TCP_KEYPOINTS], axis=1)
    n_usable = int(usable.sum())
    if n_usable < min_hand_samples:
        problems.append(
            f"{fmt.HAND_FILE} has {n_usable} hand samples with index MCP, index tip and thumb "
            f"tip estimated (of {rec.n_hand_samples} rows); processing needs at least "
            f"{min_hand_samples}: record a longer demonstration or at a higher hand rate."
        )
    return problems


def recording_limits(rec: Recording) -> list[str]:
    """What a processable recording lacks, each as one sentence (empty list: nothing).

    A recording without marker 0 is processed in the table plane of its object
    markers, one without any marker in the camera frame (hand only): it is
    processed and segmented, but gives no robot program.
    """
    limits: list[str] = []
    objects = rec.frame_seen[:, 1:].any()
    if not rec.frame_seen[:, fmt.REFERENCE_MARKER].any():
        limits.append(
            f"reference marker 0 is never seen in {fmt.FRAME_FILE}: the reference frame is "
            + (
                "the table plane of the object markers"
                if objects
                else "the camera frame (z up, z = 0 at the lowest the hand reaches)"
            )
            + "; put marker 0 flat on the table in view of the camera for the table's frame."
        )
    if not objects:
        limits.append(
            f"no object marker (1..7) is ever seen in {fmt.FRAME_FILE}: a hand-only recording; "
            "it is processed and segmented (segments with no object), a robot program needs "
            "at least one object with a marker in view."
        )
    return limits


def recording_lacks(rec: Recording) -> list[str]:
    """What a recording lacks, one short phrase each: for the ``meta.json`` importers write."""
    lacks = []
    if not rec.frame_seen[:, fmt.REFERENCE_MARKER].any():
        lacks.append("reference marker 0 (no table frame)")
    if not rec.frame_seen[:, 1:].any():
        lacks.append("object markers (a hand-only recording)")
    never = [k for k in range(fmt.N_KEYPOINTS) if not rec.keypoint_observed[:, k].any()]
    if never:
        lacks.append(f"keypoints {', '.join(map(str, never))} (never estimated)")
    return lacks


def with_lacks(rec: Recording) -> Recording:
    """``rec`` with ``meta["lacks"]`` set to :func:`recording_lacks`."""
    return replace(rec, meta={**rec.meta, "lacks": recording_lacks(rec)})


def validate_recording(
    rec: Recording, *, min_hand_samples: int = fmt.MIN_HAND_SAMPLES
) -> Recording:
    """Raise :class:`RecordingError` with the first problem, else return ``rec``."""
    problems = recording_problems(rec, min_hand_samples=min_hand_samples)
    if problems:
        where = f"{rec.source}: " if rec.source else ""
        raise RecordingError(where + problems[0])
    return rec


# ----------------------------------------------------------------------------
# writing

_T_FMT = fmt.TIME_FORMAT
_P_FMT = fmt.POSITION_FORMAT
_Q_FMT = fmt.QUATERNION_FORMAT


def _hand_table(rec: Recording) -> tuple[FloatArray, list[str]]:
    n = rec.n_hand_samples
    v = np.zeros((n, fmt.N_KEYPOINTS, fmt.HAND_BLOCK))
    t = np.where(np.isfinite(rec.keypoint_t), rec.keypoint_t, rec.hand_t[:, None])
    v[..., 0] = t
    v[..., 1] = np.arange(fmt.N_KEYPOINTS)
    v[..., 2:5] = rec.keypoints  # NaN stays NaN: "not estimated"
    cols = [_T_FMT, "%d", _P_FMT, _P_FMT, _P_FMT] * fmt.N_KEYPOINTS
    return v.reshape(n, -1), cols


def _marker_table(rec: Recording) -> tuple[FloatArray, list[str]]:
    m = rec.marker_t.shape[0]
    v = np.zeros((m, fmt.N_MARKERS, fmt.OBJECT_BLOCK))
    seen = rec.marker_seen
    v[..., 0] = np.where(seen, rec.marker_t, 0.0)
    v[..., 1] = np.where(seen, np.arange(fmt.N_MARKERS), 0)
    v[..., 2:5] = np.where(seen[..., None], rec.marker_p, 0.0)
    cols = [_T_FMT, "%d", _P_FMT, _P_FMT, _P_FMT] * fmt.N_MARKERS
    return v.reshape(m, -1), cols


def _frame_table(rec: Recording) -> tuple[FloatArray, list[str]]:
    p = rec.frame_t.shape[0]
    v = np.zeros((p, fmt.N_MARKERS, fmt.FRAME_BLOCK))
    seen = rec.frame_seen
    v[..., 0] = np.where(seen, rec.frame_t, 0.0)
    v[..., 1:4] = np.where(seen[..., None], rec.frame_p, 0.0)
    v[..., 4:8] = np.where(seen[..., None], rec.frame_q, 0.0)
    cols = [_T_FMT, _P_FMT, _P_FMT, _P_FMT, _Q_FMT, _Q_FMT, _Q_FMT, _Q_FMT] * fmt.N_MARKERS
    return v.reshape(p, -1), cols


def write_recording(
    rec: Recording,
    folder: str | Path,
    *,
    labels: Labels | None = None,
    meta: Mapping[str, Any] | None = None,
) -> Path:
    """Write ``rec`` as a recording folder (each file atomically).

    ``labels`` and ``meta`` default to the recording's own; ``labels.json``
    and ``meta.json`` are written only when there is something to write.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for name, (values, cols) in (
        (fmt.HAND_FILE, _hand_table(rec)),
        (fmt.OBJECT_FILE, _marker_table(rec)),
        (fmt.FRAME_FILE, _frame_table(rec)),
    ):
        write_table(folder / name, values, cols)
    labels = labels if labels is not None else rec.labels
    if labels is not None:
        write_labels(labels, folder / fmt.LABELS_FILE)
    meta = meta if meta is not None else rec.meta
    if meta:
        write_text_atomic(folder / fmt.META_FILE, json.dumps(meta, indent=2, sort_keys=True) + "\n")
    return folder
