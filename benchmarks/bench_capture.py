"""Capture speed: hand (MediaPipe) + markers (ArUco) per 640x480 frame on one core.

Frames: a rendered table with four ArUco cubes and the real hand photo moving across it
(``../shared/data/images/hand0.jpg``), 150 frames in memory (decoding is not timed).
Side by side: the hand landmarker in VIDEO mode (tracks the hand from frame to frame, as
``handlfd record`` runs it) against IMAGE mode (palm detection on every frame, the naive
use), and the marker corners: handlfd's edge-line fit vs OpenCV's SUBPIX refinement
(accuracy in tests/capture; OpenCV's AprilTag refinement, as accurate, took 68 ms).

    python benchmarks/bench_capture.py
"""

from __future__ import annotations

import os
import statistics
import time
from pathlib import Path

import numpy as np

PHOTO = Path(__file__).resolve().parents[2] / "shared" / "data" / "images" / "hand0.jpg"


def frames(n: int = 150) -> list[np.ndarray]:
    import cv2

    from handlfd.capture.synthetic import camera_matrix, noisy, render_markers, table_image
    from handlfd.geometry import rot_z, transform_from_Rp

    K = camera_matrix()
    rng = np.random.default_rng(0)
    photo = cv2.imread(str(PHOTO))
    out = []
    for i in range(n):
        T = {
            m: transform_from_Rp(
                np.diag([1.0, -1.0, -1.0]) @ rot_z(0.3 * m + 0.01 * i),
                np.array([-0.15 + 0.1 * m, -0.1, 0.6]),
            )
            for m in range(4)
        }
        img = render_markers(table_image(), T, K)
        x0 = 40 + (i * 3) % 360
        img[220:444, x0 : x0 + 224] = photo
        out.append(noisy(img, rng))
    return out


def per_frame_ms(fn, images: list[np.ndarray]) -> float:  # type: ignore[no-untyped-def]
    times = []
    for i, img in enumerate(images):
        t0 = time.perf_counter()
        fn(img, i / 30)
        times.append(time.perf_counter() - t0)
    return 1000 * statistics.median(times[5:])


def main() -> None:
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})  # one core
    import cv2

    from handlfd.capture.hands import HandTracker
    from handlfd.capture.markers import MarkerDetector
    from handlfd.capture.synthetic import camera_matrix

    cv2.setNumThreads(1)
    images = frames()
    K = camera_matrix()
    detector = MarkerDetector(K)
    subpix = MarkerDetector(K, corners="subpix")
    rows = []
    rows.append(
        (
            "markers, edge-line corners (handlfd)",
            per_frame_ms(lambda f, t: detector.detect(f), images),
        )
    )
    rows.append(
        ("markers, OpenCV SUBPIX corners", per_frame_ms(lambda f, t: subpix.detect(f), images))
    )
    with HandTracker(video=True) as video:
        rows.append(("hand, VIDEO mode (handlfd)", per_frame_ms(video.detect, images)))
    with HandTracker(video=False) as image:
        rows.append(
            ("hand, IMAGE mode (naive)", per_frame_ms(lambda f, t: image.detect(f), images))
        )
    with HandTracker(video=True) as video:
        both = per_frame_ms(lambda f, t: (detector.detect(f), video.detect(f, t)), images)
    rows.append(("hand + markers (handlfd record)", both))
    print("| step (640x480, one core) | median per frame [ms] | frames/s |")
    print("|---|---|---|")
    for name, ms in rows:
        print(f"| {name} | {ms:.1f} | {1000 / ms:.0f} |")
    print(
        f"\nhand + markers: {1000 / both:.0f} frames/s (goal >= 25); VIDEO vs IMAGE mode: "
        f"{rows[3][1] / rows[2][1]:.1f}x"
    )


if __name__ == "__main__":
    main()
