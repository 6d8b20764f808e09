"""Read First-Person Hand Action (FPHA) hand skeletons (Garcia-Hernando et al., CVPR 2018).

``skeleton.txt``: one line per frame, ``frame x1 y1 z1 ... x21 y21 z21`` in
millimetres, camera frame, 30 fps. FPHA orders the joints wrist, the five
MCPs (thumb .. pinky), then PIP, DIP, TIP per finger; handlfd uses the
MediaPipe order of the recording format.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from handlfd.errors import RecordingError

FPHA_FPS = 30.0

#: MediaPipe keypoint i is FPHA joint FPHA_TO_MEDIAPIPE[i].
FPHA_TO_MEDIAPIPE = np.array(
    [0, 1, 6, 7, 8, 2, 9, 10, 11, 3, 12, 13, 14, 4, 15, 16, 17, 5, 18, 19, 20]
)


def read_fpha_skeleton(
    path: str | Path, fps: float = FPHA_FPS
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Times [s] (N,) and keypoints [m] (N, 21, 3) in MediaPipe order, camera frame.

    Raises
    ------
    RecordingError
        Missing file, wrong number of values per line, or text in a number field.
    """
    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"{path} does not exist; pass an FPHA skeleton.txt file.")
    rows = []
    for line_no, line in enumerate(
        path.read_text(encoding="utf-8", errors="replace").splitlines(), 1
    ):
        if not line.strip():
            continue
        fields = line.split()
        if len(fields) != 64:
            raise RecordingError(
                f"{path} line {line_no} has {len(fields)} values, expected 64 "
                "(frame number and 21 joints x 3 coordinates)."
            )
        try:
            rows.append([float(v) for v in fields])
        except ValueError:
            raise RecordingError(
                f"{path} line {line_no} holds text where numbers belong."
            ) from None
    if not rows:
        raise RecordingError(f"{path} is empty.")
    data = np.asarray(rows)
    t = (data[:, 0] - data[0, 0]) / fps
    joints = data[:, 1:].reshape(-1, 21, 3) / 1000.0
    return t, joints[:, FPHA_TO_MEDIAPIPE]
