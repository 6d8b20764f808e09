"""MediaPipe hand landmarker (shipped model) on the real hand photo, and its 3D lift."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("cv2", reason="needs the capture extra (opencv-python)")
pytest.importorskip("mediapipe", reason="needs the capture extra (mediapipe)")

import cv2

from handlfd.capture.hands import HandTracker, camera_keypoints, model_path
from handlfd.capture.synthetic import camera_matrix, table_image
from tests.capture.scenes import PHOTO, needs_photo

pytestmark = needs_photo


def test_the_model_ships_with_the_package() -> None:
    import zipfile

    with zipfile.ZipFile(model_path()) as z:
        assert sorted(z.namelist()) == ["hand_detector.tflite", "hand_landmarks_detector.tflite"]


def test_the_real_hand_is_found_and_lifted_to_a_metric_3d_hand() -> None:
    photo = cv2.imread(str(PHOTO))
    with HandTracker(video=False) as tracker:
        hand = tracker.detect(photo)
    assert hand is not None and hand.pixels.shape == (21, 2)
    K = camera_matrix(photo.shape[1], photo.shape[0], 60.0)
    cam, rms = camera_keypoints(hand, K)
    assert rms < 8.0  # px on a 224 px photo (measured 5.2)
    assert np.all(cam[:, 2] > 0.05)  # in front of the camera
    index = np.linalg.norm(cam[8] - cam[5])  # index MCP to tip: a human finger
    assert 0.05 < index < 0.11


def test_the_hand_moving_across_a_video_is_tracked_in_nearly_every_frame() -> None:
    photo = cv2.imread(str(PHOTO))
    with HandTracker(video=True) as tracker:
        reference = tracker.detect(photo, 0.0)
    assert reference is not None
    found, offsets = 0, []
    with HandTracker(video=True) as tracker:
        for i in range(40):
            frame = table_image()
            x0, y0 = 60 + 8 * i, 120 + int(40 * np.sin(i / 6))
            frame[y0 : y0 + 224, x0 : x0 + 224] = photo
            hand = tracker.detect(frame, i / 30)
            if hand is not None:
                found += 1
                offsets.append(np.median(hand.pixels - reference.pixels, axis=0) - [x0, y0])
    assert found >= 38  # >= 95 %
    # Where it was pasted: the landmarks move with the photo (within a few pixels).
    assert np.max(np.abs(offsets)) < 6.0
