"""Hand keypoints from camera images: MediaPipe's hand landmarker, lifted to 3D.

The model bundle ships in ``capture/models`` (never downloaded). The landmarker gives
21 image landmarks (normalised pixels) and 21 "world" landmarks: metres, but centred on
the hand. Without depth, the hand's pose in the camera frame comes from fitting the
world landmarks to the image landmarks with the camera intrinsics (``solvePnP``): the
keypoints in the camera frame are the world landmarks moved by that pose. With depth
(RealSense), the image landmarks are back-projected instead (see the capture docs).
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from handlfd.errors import HandlfdError

FloatArray = NDArray[np.float64]


def model_path() -> Path:
    """The shipped hand landmarker bundle (``hand_landmarker.task``)."""
    return Path(
        str(resources.files("handlfd").joinpath("capture", "models", "hand_landmarker.task"))
    )


def _mediapipe() -> Any:
    from handlfd.extras import require

    mp = require("mediapipe", "capture", "hand tracking")
    tasks = require("mediapipe.tasks.python", "capture", "hand tracking")
    vision = require("mediapipe.tasks.python.vision", "capture", "hand tracking")
    return mp, tasks.BaseOptions, vision


@dataclass
class HandObservation:
    """One hand in one image."""

    pixels: FloatArray  # (21, 2) image landmarks [px]
    world: FloatArray  # (21, 3) hand-centred metric landmarks [m]
    handedness: str


class HandTracker:
    """MediaPipe hand landmarker in VIDEO mode (frames in time order); a context manager."""

    def __init__(self, *, min_confidence: float = 0.5, video: bool = True) -> None:
        mp, BaseOptions, vision = _mediapipe()
        self._mp = mp
        self._video = video
        mode = vision.RunningMode.VIDEO if video else vision.RunningMode.IMAGE
        options = vision.HandLandmarkerOptions(
            base_options=BaseOptions(model_asset_path=str(model_path())),
            running_mode=mode,
            num_hands=1,
            min_hand_detection_confidence=min_confidence,
            min_hand_presence_confidence=min_confidence,
            min_tracking_confidence=min_confidence,
        )
        self._landmarker = vision.HandLandmarker.create_from_options(options)
        self._last_ms = -1

    def __enter__(self) -> HandTracker:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._landmarker.close()

    def detect(self, image_bgr: NDArray[np.uint8], t_s: float = 0.0) -> HandObservation | None:
        """The hand in a BGR image at time ``t_s`` [s] (VIDEO mode needs increasing times)."""
        rgb = np.ascontiguousarray(image_bgr[..., ::-1])
        frame = self._mp.Image(image_format=self._mp.ImageFormat.SRGB, data=rgb)
        if self._video:
            ms = max(int(round(1000 * t_s)), self._last_ms + 1)
            self._last_ms = ms
            result = self._landmarker.detect_for_video(frame, ms)
        else:
            result = self._landmarker.detect(frame)
        if not result.hand_landmarks:
            return None
        h, w = image_bgr.shape[:2]
        px = np.array([[p.x * w, p.y * h] for p in result.hand_landmarks[0]])
        world = np.array([[p.x, p.y, p.z] for p in result.hand_world_landmarks[0]])
        side = result.handedness[0][0].category_name if result.handedness else ""
        return HandObservation(px, world, side)


def camera_keypoints(
    hand: HandObservation, camera_matrix: FloatArray, dist_coeffs: FloatArray | None = None
) -> tuple[FloatArray, float]:
    """Keypoints (21, 3) [m] in the camera frame, and the fit's RMS reprojection error [px].

    The world landmarks are a rigid, metric hand; ``solvePnP`` finds where that hand must
    be for its landmarks to project onto the image landmarks.
    """
    import cv2

    dist = np.zeros(5) if dist_coeffs is None else dist_coeffs
    obj = np.ascontiguousarray(hand.world, dtype=np.float64)
    img = np.ascontiguousarray(hand.pixels, dtype=np.float64)
    ok, rvec, tvec = cv2.solvePnP(obj, img, camera_matrix, dist, flags=cv2.SOLVEPNP_SQPNP)
    if not ok:
        raise HandlfdError("the hand's 3D fit failed (degenerate landmarks).")
    ok, rvec, tvec = cv2.solvePnP(
        obj,
        img,
        camera_matrix,
        dist,
        rvec,
        tvec,
        useExtrinsicGuess=True,
        flags=cv2.SOLVEPNP_ITERATIVE,
    )
    R, _ = cv2.Rodrigues(rvec)
    cam = obj @ R.T + tvec.ravel()
    reproj, _ = cv2.projectPoints(obj, rvec, tvec, camera_matrix, dist)
    rms = float(np.sqrt(np.mean(np.sum((reproj.reshape(-1, 2) - img) ** 2, axis=1))))
    return cam, rms


__all__ = ["HandObservation", "HandTracker", "camera_keypoints", "model_path"]
