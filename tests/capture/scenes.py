"""What the capture tests share: the real data and a table scene with moving cubes."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from handlfd.geometry import rot_z, transform_from_Rp
from tests.conftest import shared_data_dir

DATA = shared_data_dir()
PHOTO = (DATA / "images" / "hand0.jpg") if DATA else Path("shared-data-missing")
FPHA = (DATA / "fpha" / "Subject_1" / "close_milk" / "1" / "skeleton.txt") if DATA else PHOTO
needs_photo = pytest.mark.skipif(not PHOTO.is_file(), reason="needs ../shared/data (hand photo)")


def table_scene(i: int, n: int) -> dict[int, np.ndarray]:
    """Marker poses in the world (table) frame at frame i of n: the reference, a cube
    standing and a cube sliding and turning."""
    s = i / (n - 1)
    return {
        0: transform_from_Rp(np.eye(3), np.array([-0.1, 0.15, 0.0])),
        2: transform_from_Rp(rot_z(0.4), np.array([0.08, -0.12, 0.06])),
        3: transform_from_Rp(rot_z(-0.3 + 0.8 * s), np.array([-0.05 + 0.15 * s, 0.0, 0.06])),
    }


#: A demonstration whose skills the segmentation finds in its rendered video: two pushes,
#: each followed by the rise (push(3), move_to, push(5), move_to; 8.5 s at 10 frames/s).
PUSHES = {"sequence": "push@3,push@5", "seed": 4, "speed": 1.5}


def _hand_cutout(photo: np.ndarray) -> np.ndarray:
    """The hand of the photo as a 0..1 mask (GrabCut inside a box around it): pasted
    alone, the hand hides the markers under it only, as a real one does."""
    import cv2

    cv2.setRNGSeed(0)
    mask = np.zeros(photo.shape[:2], np.uint8)
    bgd, fgd = np.zeros((1, 65)), np.zeros((1, 65))
    cv2.grabCut(photo, mask, (30, 12, 165, 212), bgd, fgd, 8, cv2.GC_INIT_WITH_RECT)
    return np.isin(mask, (cv2.GC_FGD, cv2.GC_PR_FGD)).astype(np.float32)


def _tcp_in_photo(photo: np.ndarray, K: np.ndarray) -> tuple[np.ndarray, float]:
    """Where the hand tracker puts the TCP in the photo: its pixel in the photo (at scale
    1) and its depth [m] times the scale the photo was pasted at."""
    import cv2

    from handlfd.capture.hands import HandTracker, camera_keypoints
    from handlfd.capture.synthetic import table_image
    from handlfd.mapping.tcp import raw_tcp

    scale, corner = 0.7, np.array([250, 150])
    image = table_image()
    pasted = cv2.resize(photo, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    image[corner[1] : corner[1] + pasted.shape[0], corner[0] : corner[0] + pasted.shape[1]] = pasted
    with HandTracker(video=False) as tracker:
        hand = tracker.detect(image)
    assert hand is not None, "the hand tracker finds no hand in the photo"
    keypoints, _ = camera_keypoints(hand, K)
    tcp = raw_tcp(keypoints[None], np.eye(4))[0][0]
    pixel = (K @ tcp)[:2] / tcp[2]
    return (pixel - corner) / scale, float(tcp[2] * scale)


def _paste(image: np.ndarray, photo: np.ndarray, alpha: np.ndarray, scale: float, corner) -> None:  # type: ignore[no-untyped-def]
    """``photo`` (its ``alpha`` mask) scaled by ``scale`` into ``image`` at ``corner``."""
    import cv2

    ph = cv2.resize(photo, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    a = cv2.resize(alpha, (ph.shape[1], ph.shape[0]), interpolation=cv2.INTER_LINEAR)[..., None]
    x0, y0 = int(round(corner[0])), int(round(corner[1]))
    h, w = image.shape[:2]
    xs, ys, xe, ye = max(0, x0), max(0, y0), min(w, x0 + ph.shape[1]), min(h, y0 + ph.shape[0])
    if xe > xs and ye > ys:
        a, ph = a[ys - y0 : ye - y0, xs - x0 : xe - x0], ph[ys - y0 : ye - y0, xs - x0 : xe - x0]
        image[ys:ye, xs:xe] = (image[ys:ye, xs:xe] * (1 - a) + ph * a).astype(np.uint8)


def render_demonstration(path: Path, fps: float = 10.0, **synth: Any):  # type: ignore[no-untyped-def]
    """A video of a synthesized demonstration (``synth``: synthesize's arguments, default
    PUSHES): the marker 0 and the cubes at their true poses, the hand photo where the
    hand's TCP truly is (scaled to its depth); the synthesized demonstration, whose
    labels say what was done."""
    import cv2
    import imageio.v2 as imageio

    from handlfd.capture.synthetic import camera_matrix, noisy, render_markers, table_image
    from handlfd.geometry import invert_transform, matrix_from_quat
    from handlfd.synth import synthesize

    args = {**PUSHES, **synth}
    demo = synthesize(
        args.pop("sequence"), noise="clean", hand_rate_hz=fps, camera_distance_m=0.65,
        camera_elevation_deg=50.0, **args,
    )  # fmt: skip
    truth, K = demo.truth, camera_matrix()
    T_cam_ref = invert_transform(truth.T_ref_cam)
    photo = cv2.imread(str(PHOTO))
    alpha = _hand_cutout(photo)
    tcp_pixel, depth_scale = _tcp_in_photo(photo, K)
    rng = np.random.default_rng(1)
    encoder = {"codec": "libx264", "quality": 8, "output_params": ["-preset", "ultrafast"]}
    with imageio.get_writer(path, fps=fps, macro_block_size=1, **encoder) as w:
        for i in range(len(truth.t)):
            poses = {0: T_cam_ref}
            for k, m in enumerate(truth.object_ids):
                T_ref_obj = transform_from_Rp(
                    matrix_from_quat(truth.q_ref_obj[i, k]), truth.p_ref_obj[i, k]
                )
                poses[int(m)] = T_cam_ref @ T_ref_obj
            frame = render_markers(table_image(), poses, K)
            tcp = T_cam_ref[:3, :3] @ truth.p_ref_tcp[i] + T_cam_ref[:3, 3]
            scale = depth_scale / tcp[2]
            _paste(frame, photo, alpha, scale, (K @ tcp)[:2] / tcp[2] - scale * tcp_pixel)
            w.append_data(noisy(frame, rng)[..., ::-1])  # imageio takes RGB
    return demo
