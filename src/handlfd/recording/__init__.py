"""Read, write and check recordings (``shared/spec/recording-format.md``).

>>> from handlfd.recording import read_recording, validate_recording
>>> rec = validate_recording(read_recording("my_demo/"))  # doctest: +SKIP
"""

from handlfd.recording.format import (
    FRAME_FILE,
    HAND_FILE,
    KEYPOINT_NAMES,
    LABELS_FILE,
    META_FILE,
    MIN_HAND_SAMPLES,
    OBJECT_FILE,
)
from handlfd.recording.labels import (
    DEFAULT_SKILLS,
    Labels,
    Segment,
    labels_from_json,
    read_labels,
    write_labels,
)
from handlfd.recording.recording import (
    Recording,
    Repairs,
    read_recording,
    recording_lacks,
    recording_limits,
    recording_problems,
    validate_recording,
    with_lacks,
    write_recording,
)
from handlfd.recording.summary import summarize

__all__ = [
    "DEFAULT_SKILLS",
    "FRAME_FILE",
    "HAND_FILE",
    "KEYPOINT_NAMES",
    "LABELS_FILE",
    "META_FILE",
    "MIN_HAND_SAMPLES",
    "OBJECT_FILE",
    "Labels",
    "Recording",
    "Repairs",
    "Segment",
    "labels_from_json",
    "read_labels",
    "read_recording",
    "recording_lacks",
    "recording_limits",
    "recording_problems",
    "summarize",
    "validate_recording",
    "with_lacks",
    "write_labels",
    "write_recording",
]
