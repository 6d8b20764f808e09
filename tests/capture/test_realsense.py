"""record --realsense without hardware: a RealSense recording written by pyrealsense2's
software_device + recorder (rendered colour, a depth image of the scene), played back."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("cv2", reason="needs the capture extra (opencv-python)")
pytest.importorskip("mediapipe", reason="needs the capture extra (mediapipe)")
pytest.importorskip(
    "pyrealsense2", reason="needs pyrealsense2 (and libusb-1.0-0)", exc_type=ImportError
)

import cv2
import pyrealsense2 as rs

from handlfd.capture.synthetic import (
    camera_matrix,
    look_at_table,
    noisy,
    render_markers,
    table_image,
)
from handlfd.cli import main
from handlfd.geometry import invert_transform
from handlfd.recording import read_recording
from tests.capture.scenes import PHOTO, needs_photo, table_scene

pytestmark = needs_photo
W, H, N = 640, 480, 40
HAND_DEPTH_M = 0.45


def _write(path: Path) -> dict[int, list[np.ndarray]]:
    """A .db3 RealSense recording of the rendered scene with its depth; the true poses."""
    K = camera_matrix(W, H)
    W_T_C = look_at_table()
    C_T_W = invert_transform(W_T_C)
    # Depth of the table plane z = 0 along each pixel's ray (cubes ignored), and the hand.
    u, v = np.meshgrid(np.arange(W), np.arange(H))
    rays = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u, float)], -1)
    z_world = rays @ W_T_C[:3, :3].T[:, 2]
    table = -W_T_C[2, 3] / z_world  # the camera's z at the table
    intr = rs.intrinsics()
    intr.width, intr.height, intr.ppx, intr.ppy = W, H, K[0, 2], K[1, 2]
    intr.fx, intr.fy = K[0, 0], K[1, 1]
    intr.model, intr.coeffs = rs.distortion.brown_conrady, [0.0] * 5
    device = rs.software_device()
    depth_sensor, color_sensor = device.add_sensor("Depth"), device.add_sensor("Color")
    depth_sensor.add_read_only_option(rs.option.depth_units, 0.001)

    def stream(kind, fmt, bpp, uid):  # type: ignore[no-untyped-def]
        s = rs.video_stream()
        s.type, s.index, s.uid, s.width, s.height, s.fps = kind, 0, uid, W, H, 30
        s.bpp, s.fmt, s.intrinsics = bpp, fmt, intr
        return s

    dp = depth_sensor.add_video_stream(stream(rs.stream.depth, rs.format.z16, 2, 0))
    cp = color_sensor.add_video_stream(stream(rs.stream.color, rs.format.bgr8, 3, 1))
    dp, cp = dp.as_video_stream_profile(), cp.as_video_stream_profile()
    identity = rs.extrinsics()
    identity.rotation, identity.translation = [1, 0, 0, 0, 1, 0, 0, 0, 1], [0, 0, 0]
    dp.register_extrinsics_to(cp, identity)
    recorder = rs.recorder(str(path), device)
    q1, q2 = rs.frame_queue(100), rs.frame_queue(100)
    depth_sensor.open(dp)
    color_sensor.open(cp)
    depth_sensor.start(q1)
    color_sensor.start(q2)
    photo = cv2.imread(str(PHOTO))
    rng = np.random.default_rng(2)
    truth: dict[int, list[np.ndarray]] = {0: [], 2: [], 3: []}
    for i in range(N):
        poses = {m: C_T_W @ T for m, T in table_scene(i, N).items()}
        for m, T in poses.items():
            truth[m].append(T)
        color = noisy(render_markers(table_image(), poses, K), rng)
        depth = table.copy()
        x0, y0 = 400 + int(16 * np.sin(i / 8)), 245
        color[y0 : y0 + 224, x0 : x0 + 224] = photo
        depth[y0 : y0 + 224, x0 : x0 + 224] = HAND_DEPTH_M
        z16 = np.clip(np.round(depth * 1000), 0, 65535).astype(np.uint16)
        for sensor, profile, pixels, bpp in (
            (depth_sensor, dp, z16, 2),
            (color_sensor, cp, color, 3),
        ):
            f = rs.software_video_frame()
            f.pixels, f.bpp, f.stride = np.ascontiguousarray(pixels), bpp, W * bpp
            f.timestamp, f.frame_number = i * 1000 / 30, i
            f.domain, f.profile = rs.timestamp_domain.hardware_clock, profile
            if bpp == 2:
                f.depth_units = 0.001
            sensor.on_video_frame(f)
    for sensor in (depth_sensor, color_sensor):
        sensor.stop()
        sensor.close()
    recorder.pause()
    del recorder, device
    return truth


def test_record_a_realsense_recording_uses_its_depth(tmp_path: Path) -> None:
    bag = tmp_path / "take.db3"
    truth = _write(bag)
    out = tmp_path / "rec"
    assert main(["record", "--realsense", str(bag), "--out", str(out)]) == 0
    rec = read_recording(out)
    meta = json.loads((out / "meta.json").read_text())
    assert meta["hand_3d"].startswith("aligned depth")
    assert rec.n_hand_samples >= N - 2  # the player pairs frames from the second on
    seen = np.all(np.isfinite(rec.keypoints), axis=(1, 2))
    assert seen.mean() >= 0.95
    # The hand's keypoints sit at the depth the camera measured (the pasted photo: 0.45 m).
    np.testing.assert_allclose(rec.keypoints[seen, 8, 2], HAND_DEPTH_M, atol=0.002)
    # Marker poses: frames are matched by order (the first pair is not played back).
    k = N - rec.n_hand_samples
    for m, poses in truth.items():
        T = np.stack(poses)[k:]
        ok = np.isfinite(rec.frame_p[:, m, 0])
        assert ok.mean() >= 0.95
        pos = np.linalg.norm(rec.frame_p[ok, m] - T[ok, :3, 3], axis=1)
        assert np.percentile(pos, 95) < 0.005, (m, pos.max())
    # The colour frames are kept as the raw video.
    cap = cv2.VideoCapture(str(out / "video.mp4"))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == rec.n_hand_samples
    cap.release()
    assert main(["process", str(out), "--out", str(tmp_path / "run")]) == 0
    assert main(["record", "--realsense", str(tmp_path / "none.db3"), "--out", "x"]) == 2
