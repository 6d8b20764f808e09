"""Record a demonstration from a video file: hand keypoints and marker poses per frame.

Per frame: the ArUco markers (:mod:`handlfd.capture.markers`) and the hand
(:mod:`handlfd.capture.hands`, VIDEO mode, 3D by the PnP fit of its metric landmarks).
Written: the recording folder of ``recording-format.md`` (zero blocks where a marker is
not seen, NaN keypoints where the hand is not), the raw video beside it and
``meta.json`` (camera, markers, what was seen).
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from handlfd.errors import HandlfdError

FloatArray = NDArray[np.float64]


@dataclass
class Camera:
    """Pinhole intrinsics (OpenCV): matrix (3, 3), distortion (5,), image size."""

    matrix: FloatArray
    dist: FloatArray
    width: int
    height: int
    source: str

    @classmethod
    def load(cls, path: str | Path) -> Camera:
        """From ``calibration.json`` (``camera_matrix``, ``dist_coeffs``, ``width``, ``height``)."""
        path = Path(path)
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
            K = np.asarray(doc["camera_matrix"], dtype=np.float64)
            dist = np.asarray(doc.get("dist_coeffs", [0, 0, 0, 0, 0]), dtype=np.float64).ravel()
            width, height = int(doc["width"]), int(doc["height"])
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise HandlfdError(
                f"{path}: not a camera calibration ({exc}); write one with handlfd calibrate."
            ) from None
        if K.shape != (3, 3) or not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
            raise HandlfdError(f"{path}: camera_matrix must be 3 x 3 with positive focal lengths.")
        return cls(K, dist, width, height, str(path))

    @classmethod
    def from_fov(cls, width: int, height: int, hfov_deg: float) -> Camera:
        f = 0.5 * width / np.tan(np.radians(hfov_deg) / 2)
        K = np.array([[f, 0.0, width / 2], [0.0, f, height / 2], [0.0, 0.0, 1.0]])
        return cls(
            K, np.zeros(5), width, height, f"assumed: {hfov_deg:g} deg horizontal field of view"
        )


def record_video(
    video: str | Path,
    out: Path,
    *,
    camera: Camera | None = None,
    hfov_deg: float = 60.0,
    dictionary: str = "DICT_4X4_50",
    marker_size_m: float = 0.05,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Write the recording of ``video`` into folder ``out`` (created by the caller); its meta."""
    import cv2

    from handlfd.capture.hands import HandTracker, camera_keypoints
    from handlfd.capture.markers import MarkerDetector
    from handlfd.geometry import quat_from_matrix
    from handlfd.recording import Recording, write_recording

    video = Path(video)
    if not video.is_file():
        raise HandlfdError(f"{video} does not exist; pass a video file.")
    cap = cv2.VideoCapture(str(video))
    if not cap.isOpened():
        raise HandlfdError(f"{video} is not a video OpenCV can read (try an .mp4 or .avi).")
    fps = float(cap.get(cv2.CAP_PROP_FPS)) or 30.0
    n_frames = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    width, height = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
    camera = camera or Camera.from_fov(width, height, hfov_deg)
    if (camera.width, camera.height) != (width, height):
        raise HandlfdError(
            f"the calibration is for {camera.width} x {camera.height} images, the video is "
            f"{width} x {height}: calibrate this camera at this resolution."
        )
    detector = MarkerDetector(camera.matrix, camera.dist, marker_size_m, dictionary)
    times, keypoints, poses = [], [], []
    with HandTracker(video=True) as tracker:
        i = 0
        while True:
            ok, frame = cap.read()
            if not ok:
                break
            t = i / fps
            markers = detector.detect(frame)
            hand = tracker.detect(frame, t)
            kp = np.full((21, 3), np.nan)
            if hand is not None:
                kp, _ = camera_keypoints(hand, camera.matrix, camera.dist)
            times.append(t)
            keypoints.append(kp)
            poses.append({m: T for m, (T, _) in markers.items()})
            i += 1
            if progress is not None:
                progress(i, n_frames)
    cap.release()
    if not times:
        raise HandlfdError(f"{video} has no frames OpenCV can decode.")
    n = len(times)
    t = np.asarray(times)
    kps = np.stack(keypoints)
    frame_p = np.full((n, 8, 3), np.nan)
    frame_q = np.full((n, 8, 4), np.nan)
    for k, seen in enumerate(poses):
        for m, T in seen.items():
            frame_p[k, m] = T[:3, 3]
            frame_q[k, m] = quat_from_matrix(T[:3, :3])
    frame_t = np.where(np.isfinite(frame_p[..., 0]), t[:, None], np.nan)
    hand_seen = np.all(np.isfinite(kps), axis=(1, 2))
    meta = {
        "source": "handlfd record --video",
        "video": video.name,
        "fps": fps,
        "frames": n,
        "camera": {
            "matrix": camera.matrix.round(6).tolist(),
            "dist_coeffs": camera.dist.round(8).tolist(),
            "width": width,
            "height": height,
            "from": camera.source,
        },
        "markers": {"dictionary": dictionary, "size_m": marker_size_m},
        "seen": {
            "hand": float(hand_seen.mean()),
            **{str(m): float(np.isfinite(frame_t[:, m]).mean()) for m in range(8)},
        },
        "hand_3d": "MediaPipe world landmarks fitted to the image landmarks (PnP)",
    }
    rec = Recording(
        hand_t=t,
        keypoint_t=np.repeat(t[:, None], 21, axis=1),  # a block keeps its time; NaN = unseen
        keypoints=kps,
        marker_t=frame_t.copy(),
        marker_p=frame_p.copy(),
        frame_t=frame_t,
        frame_p=frame_p,
        frame_q=frame_q,
        meta=meta,
    )
    write_recording(rec, out)
    shutil.copyfile(video, out / f"video{video.suffix.lower()}")
    return meta
