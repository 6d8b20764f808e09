"""FPHA hand skeletons (``skeleton.txt``) into a recording: the hand only, no markers.

FPHA has no object markers, so the recording has no reference frame: ``inspect`` reads
it (and says so); it is processed in the camera frame and segmented by the hand alone
(segments with no object); no robot program follows from it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from handlfd.recording.fpha import FPHA_FPS, read_fpha_skeleton


def import_fpha(path: str | Path, fps: float = FPHA_FPS) -> Any:
    """A :class:`~handlfd.recording.Recording` of an FPHA ``skeleton.txt`` (camera frame)."""
    from handlfd.recording import Recording, with_lacks

    t, keypoints = read_fpha_skeleton(path, fps=fps)
    n = t.size
    seen = np.all(np.isfinite(keypoints), axis=2) & np.any(keypoints != 0.0, axis=2)
    keypoints = np.where(seen[..., None], keypoints, np.nan)
    empty3 = np.full((n, 8, 3), np.nan)
    return with_lacks(
        Recording(
            hand_t=t,
            keypoint_t=np.where(seen, t[:, None], np.nan),
            keypoints=keypoints,
            marker_t=np.full((n, 8), np.nan),
            marker_p=empty3,
            frame_t=np.full((n, 8), np.nan),
            frame_p=empty3.copy(),
            frame_q=np.full((n, 8, 4), np.nan),
            meta={
                "source": "fpha skeleton",
                "file": str(path),
                "rate_hz": fps,
                "note": "FPHA has no object markers: no reference frame, no objects.",
            },
        )
    )
