"""Constants of the recording format (``shared/spec/recording-format.md``).

A recording is a folder with three CSV files in the camera frame (OpenCV
optical convention) plus optional ``labels.json`` and ``meta.json``.
"""

from __future__ import annotations

import numpy as np

HAND_FILE = "hand_trajectory.csv"
OBJECT_FILE = "object_trajectory.csv"
FRAME_FILE = "coordinate_frame.csv"
LABELS_FILE = "labels.json"
META_FILE = "meta.json"

N_KEYPOINTS = 21
N_MARKERS = 8
HAND_BLOCK = 5  # t, k, x, y, z
OBJECT_BLOCK = 5  # t, m, x, y, z
FRAME_BLOCK = 8  # t, tx, ty, tz, qx, qy, qz, qw
HAND_COLUMNS = N_KEYPOINTS * HAND_BLOCK  # 105
OBJECT_COLUMNS = N_MARKERS * OBJECT_BLOCK  # 40
FRAME_COLUMNS = N_MARKERS * FRAME_BLOCK  # 64

REFERENCE_MARKER = 0
OBJECT_MARKERS = tuple(range(1, N_MARKERS))

#: Hand samples the processing needs at least (thesis 3.3: filtfilt needs 30).
MIN_HAND_SAMPLES = 30

KEYPOINT_NAMES = (
    "wrist",
    "thumb CMC",
    "thumb MCP",
    "thumb IP",
    "thumb tip",
    "index MCP",
    "index PIP",
    "index DIP",
    "index tip",
    "middle MCP",
    "middle PIP",
    "middle DIP",
    "middle tip",
    "ring MCP",
    "ring PIP",
    "ring DIP",
    "ring tip",
    "pinky MCP",
    "pinky PIP",
    "pinky DIP",
    "pinky tip",
)

WRIST = 0
THUMB_TIP = 4  # T
INDEX_MCP = 5  # B, the "index finger ankle"
INDEX_TIP = 8  # I
#: The keypoints the TCP is made of (B, I, T): a hand sample without them is no hand.
TCP_KEYPOINTS = [INDEX_MCP, INDEX_TIP, THUMB_TIP]
MIDDLE_MCP = 9
RING_MCP = 13
PINKY_MCP = 17

#: Bones of the hand skeleton as (parent, child) keypoint pairs (MediaPipe topology).
HAND_BONES = (
    (0, 1), (1, 2), (2, 3), (3, 4),
    (0, 5), (5, 6), (6, 7), (7, 8),
    (5, 9), (9, 10), (10, 11), (11, 12),
    (9, 13), (13, 14), (14, 15), (15, 16),
    (13, 17), (0, 17), (17, 18), (18, 19), (19, 20),
)  # fmt: skip

#: How the CSV files write a time [s], a position [m] and a quaternion component.
TIME_FORMAT = "%.6f"
POSITION_FORMAT = "%.6f"
QUATERNION_FORMAT = "%.8f"

HAND_FIELDS = ("t", "k", "x", "y", "z")
OBJECT_FIELDS = ("t", "m", "x", "y", "z")
FRAME_FIELDS = ("t", "tx", "ty", "tz", "qx", "qy", "qz", "qw")

#: The thesis's tracker remap (eq. 3.1): (e_x, e_y, e_z) -> (e_z, e_y, -e_x).
THESIS_AXIS_REMAP = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])


def describe_column(file: str, column: int) -> str:
    """Human description of a 0-based column: ``"column 37 (block 7 'index DIP', field y)"``."""
    if file == HAND_FILE:
        block, field = divmod(column, HAND_BLOCK)
        name = KEYPOINT_NAMES[block] if block < N_KEYPOINTS else "?"
        return f"column {column + 1} (keypoint {block} '{name}', field {HAND_FIELDS[field]})"
    if file == OBJECT_FILE:
        block, field = divmod(column, OBJECT_BLOCK)
        return f"column {column + 1} (marker {block}, field {OBJECT_FIELDS[field]})"
    block, field = divmod(column, FRAME_BLOCK)
    return f"column {column + 1} (marker {block}, field {FRAME_FIELDS[field]})"


#: Where a message sends a reader for the layout: the description ships with handlfd.
SEE_FORMAT = "`handlfd formats` prints the layout"


def format_text() -> str:
    """The recording format's description (recording-format.md, packaged with handlfd)."""
    from importlib.resources import files

    return files("handlfd.recording").joinpath("recording-format.md").read_text(encoding="utf-8")
