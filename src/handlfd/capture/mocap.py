"""Motion capture (Qualisys TSV export) into a recording, with a YAML mapping.

The TSV: header lines ``KEY<TAB>value...`` (``NO_OF_FRAMES``, ``FREQUENCY``,
``MARKER_NAMES``, ...), optionally a column line (``Frame  Time  name X ...``),
then one row per frame with X, Y, Z per marker in millimetres (``0 0 0`` or empty
fields: not seen). The mapping says which markers are which:

.. code-block:: yaml

    units: mm              # of the TSV (mm, the Qualisys default, or m)
    reference: 0           # the object that is the reference (written as marker 0)
    hand:                  # keypoint id (MediaPipe order) -> marker name
      4: thumb_tip
      5: index_mcp
      8: index_tip
    objects:               # marker id -> three marker names on its top face
      0: [table_a, table_b, table_c]
      3: [cube3_a, cube3_b, cube3_c]

Keypoints the mapping does not name are NaN (the hand-to-gripper mapping needs 4,
5 and 8). An object's pose: origin at the centroid of its three markers, x towards the
second, z the normal of their plane, pointing away from the table (up in the capture
frame, whose z the mapping may flip with ``up: -z``); the recording's "camera frame" is
the capture frame.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from handlfd.errors import RecordingError
from handlfd.geometry import quat_from_matrix

FloatArray = NDArray[np.float64]
N_KEYPOINTS = 21
N_MARKERS = 8


def read_qualisys_tsv(path: str | Path) -> tuple[FloatArray, list[str], FloatArray]:
    """Times [s] (N,), marker names, positions (N, M, 3) in the file's units (NaN: unseen)."""
    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"{path} does not exist; pass a Qualisys TSV export (3D data).")
    lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    header: dict[str, list[str]] = {}
    row = 0
    while row < len(lines):
        fields = lines[row].rstrip("\n").split("\t")
        key = fields[0].strip()
        if not key or _is_number(key):
            break
        if key == "Frame":  # the column line of newer exports
            row += 1
            break
        header[key] = [f.strip() for f in fields[1:]]
        row += 1
    names = [n for n in header.get("MARKER_NAMES", []) if n]
    if not names:
        raise RecordingError(
            f"{path}: no MARKER_NAMES line; export the 3D data as TSV from Qualisys "
            "Track Manager with its header."
        )
    try:
        rate = float(header["FREQUENCY"][0])
    except (KeyError, IndexError, ValueError):
        raise RecordingError(f"{path}: no FREQUENCY line (the capture rate in Hz).") from None
    if not rate > 0:
        raise RecordingError(f"{path}: FREQUENCY must be positive, not {rate}.")
    data: list[list[float]] = []
    times: list[float] = []
    for number, line in enumerate(lines[row:], row + 1):
        if not line.strip():
            continue
        fields = line.split("\t")
        # Rows of newer exports start with the frame number and the time.
        lead = 2 if len(fields) >= 3 * len(names) + 2 else 0
        values = fields[lead : lead + 3 * len(names)]
        if len(values) < 3 * len(names):
            raise RecordingError(
                f"{path} line {number} has {len(fields)} fields; {len(names)} markers need "
                f"{3 * len(names)} (X, Y, Z each). The file is cut short or not 3D data."
            )
        try:
            data.append([float(v) if v.strip() else np.nan for v in values])
            times.append(float(fields[1]) if lead else len(times) / rate)
        except ValueError:
            raise RecordingError(f"{path} line {number} holds text where numbers belong.") from None
    if not data:
        raise RecordingError(f"{path} has a header but no frames.")
    p = np.asarray(data, dtype=np.float64).reshape(len(data), len(names), 3)
    p[np.all(p == 0.0, axis=2)] = np.nan  # 0 0 0: not seen
    t = np.asarray(times)
    return t - t[0], names, p


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def load_mapping(path: str | Path) -> dict[str, Any]:
    """The YAML mapping, checked (clear errors for what is wrong)."""
    from handlfd.extras import require

    yaml = require("yaml", None, "the mocap importer", RecordingError)
    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"{path} does not exist; write the marker mapping (YAML).")
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        raise RecordingError(f"{path} is not valid YAML ({exc}).") from None
    if not isinstance(doc, dict) or not (doc.get("objects") or doc.get("hand")):
        raise RecordingError(f"{path}: the mapping needs 'hand' and/or 'objects'.")
    units = doc.get("units", "mm")
    if units not in ("mm", "m"):
        raise RecordingError(f"{path}: units must be mm or m, not {units!r}.")
    hand = {int(k): str(v) for k, v in (doc.get("hand") or {}).items()}
    bad = [k for k in hand if not 0 <= k < N_KEYPOINTS]
    if bad:
        raise RecordingError(f"{path}: hand keypoint ids are 0..20 (MediaPipe order), not {bad}.")
    objects: dict[int, list[str]] = {}
    for k, v in dict(doc.get("objects") or {}).items():
        if not isinstance(v, list) or len(v) != 3:
            raise RecordingError(f"{path}: object {k} needs a list of three marker names.")
        objects[int(k)] = [str(x) for x in v]
    # No reference object: the recording has no marker 0 (processed in the table plane of
    # the objects, or, with none, in the capture frame with the mapping's up).
    reference = doc.get("reference", 0 if 0 in objects else None)
    if reference is not None and int(reference) not in objects:
        raise RecordingError(
            f"{path}: the reference object {reference} is not among the objects "
            f"({', '.join(map(str, sorted(objects))) or 'none'})."
        )
    reference = None if reference is None else int(reference)
    ids = {0 if k == reference else k for k in objects}
    if len(ids) != len(objects) or not all(0 <= k < N_MARKERS for k in ids):
        raise RecordingError(
            f"{path}: object ids are 1..7 (the reference becomes 0) and must not repeat."
        )
    up = doc.get("up", "z")
    if up not in ("z", "-z"):
        raise RecordingError(f"{path}: up must be z or -z, not {up!r}.")
    return {"units": units, "hand": hand, "objects": objects, "reference": reference, "up": up}


def _pose(a: FloatArray, b: FloatArray, c: FloatArray, up: float) -> tuple[FloatArray, FloatArray]:
    """Origin and rotation (n, 3), (n, 3, 3) of three markers' frames (NaN where unseen)."""
    origin = (a + b + c) / 3.0
    x = b - a
    z = np.cross(b - a, c - a)
    z *= np.sign(z[:, 2:3] * up + 1e-12)  # away from the table
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    z /= np.linalg.norm(z, axis=1, keepdims=True)
    y = np.cross(z, x)
    return origin, np.stack([x, y, z], axis=2)


def import_mocap(tsv: str | Path, mapping: str | Path) -> Any:
    """A :class:`~handlfd.recording.Recording` from a Qualisys TSV and its mapping."""
    from handlfd.recording import Recording, with_lacks

    t, names, p = read_qualisys_tsv(tsv)
    m = load_mapping(mapping)
    scale = 0.001 if m["units"] == "mm" else 1.0
    index = {n: i for i, n in enumerate(names)}
    wanted = {*m["hand"].values(), *(n for v in m["objects"].values() for n in v)}
    missing = sorted(n for n in wanted if n not in index)
    if missing:
        raise RecordingError(
            f"{tsv} has no marker {', '.join(missing)} named in {mapping}; it has "
            f"{', '.join(names[:12])}{' ...' if len(names) > 12 else ''}."
        )
    n = t.size
    keypoints = np.full((n, N_KEYPOINTS, 3), np.nan)
    for k, name in m["hand"].items():
        keypoints[:, k] = p[:, index[name]] * scale
    keypoint_t = np.where(np.all(np.isfinite(keypoints), axis=2), t[:, None], np.nan)
    marker_p = np.full((n, N_MARKERS, 3), np.nan)
    frame_p = np.full((n, N_MARKERS, 3), np.nan)
    frame_q = np.full((n, N_MARKERS, 4), np.nan)
    up = 1.0 if m["up"] == "z" else -1.0
    for k, trio in m["objects"].items():
        mid = 0 if k == m["reference"] else k
        a, b, c = (p[:, index[x]] * scale for x in trio)
        origin, R = _pose(a, b, c, up)
        seen = np.all(np.isfinite(origin), axis=1) & np.all(np.isfinite(R), axis=(1, 2))
        marker_p[seen, mid] = origin[seen]
        frame_p[seen, mid] = origin[seen]
        if seen.any():
            frame_q[seen, mid] = quat_from_matrix(R[seen])
    marker_t = np.where(np.all(np.isfinite(marker_p), axis=2), t[:, None], np.nan)
    meta = {
        "source": "qualisys tsv",
        "file": str(tsv),
        "mapping": str(mapping),
        "rate_hz": float(1.0 / np.median(np.diff(t))) if n > 1 else None,
        "frame": "the capture frame (the recording's camera frame)",
        "camera_up": [0.0, 0.0, up],
    }
    return with_lacks(
        Recording(
            hand_t=t,
            keypoint_t=keypoint_t,
            keypoints=keypoints,
            marker_t=marker_t,
            marker_p=marker_p,
            frame_t=marker_t.copy(),
            frame_p=frame_p,
            frame_q=frame_q,
            meta=meta,
        )
    )
