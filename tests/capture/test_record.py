"""handlfd record --video on a rendered video: ArUco cubes at known moving poses, the real
hand photo pasted and moving; the recording must hold the truth and process."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("cv2", reason="needs the capture extra (opencv-python)")
pytest.importorskip("mediapipe", reason="needs the capture extra (mediapipe)")
pytest.importorskip("imageio_ffmpeg", reason="writing the test video needs imageio-ffmpeg")

import cv2

from handlfd.capture.synthetic import (
    camera_matrix,
    look_at_table,
    noisy,
    render_markers,
    table_image,
)
from handlfd.cli import main
from handlfd.geometry import invert_transform, matrix_from_quat
from handlfd.recording import read_recording
from tests.capture.scenes import PHOTO, needs_photo, table_scene

pytestmark = needs_photo
FPS, N = 30, 75


def _render(path: Path) -> dict[int, list[np.ndarray]]:
    import imageio.v2 as imageio

    K = camera_matrix()
    C_T_W = invert_transform(look_at_table())
    photo = cv2.imread(str(PHOTO))
    rng = np.random.default_rng(11)
    truth: dict[int, list[np.ndarray]] = {0: [], 2: [], 3: []}
    with imageio.get_writer(path, fps=FPS, codec="libx264", quality=10, macro_block_size=1) as w:
        for i in range(N):
            poses = {m: C_T_W @ T for m, T in table_scene(i, N).items()}
            for m, T in poses.items():
                truth[m].append(T)
            frame = render_markers(table_image(), poses, K)
            x0, y0 = 400 + int(16 * np.sin(i / 8)), 245 + int(10 * np.cos(i / 9))  # not on a cube
            frame[y0 : y0 + 224, x0 : x0 + 224] = photo
            w.append_data(noisy(frame, rng)[..., ::-1])  # imageio takes RGB
    return truth


def test_record_a_video_gives_the_markers_the_hand_and_a_recording(tmp_path: Path) -> None:
    video = tmp_path / "take.mp4"
    truth = _render(video)
    calib = tmp_path / "calibration.json"
    K = camera_matrix()
    calib.write_text(
        json.dumps(
            {"camera_matrix": K.tolist(), "dist_coeffs": [0] * 5, "width": 640, "height": 480}
        )
    )
    out = tmp_path / "rec"
    args = ["record", "--video", str(video), "--calibration", str(calib), "--out", str(out)]
    assert main(args) == 0
    rec = read_recording(out)
    assert rec.n_hand_samples == N
    meta = json.loads((out / "meta.json").read_text())
    assert meta["seen"]["hand"] >= 0.95
    assert (out / "video.mp4").is_file()
    for m, poses in truth.items():
        seen = np.isfinite(rec.frame_p[:, m, 0])
        assert seen.mean() >= 0.95, m
        T = np.stack(poses)
        pos = np.linalg.norm(rec.frame_p[seen, m] - T[seen, :3, 3], axis=1)
        R = matrix_from_quat(rec.frame_q[seen, m])
        cos = (np.einsum("nij,nij->n", R, T[seen, :3, :3]) - 1) / 2
        ang = np.degrees(np.arccos(np.clip(cos, -1, 1)))
        # Single frames of a 5 cm marker 0.55-0.75 m away, video-compressed (measured: medians
        # 0.8-2.4 mm and 0.2-1.4 deg, worst frame 5.7 mm and 1.5 deg).
        assert np.percentile(pos, 95) < 0.005 and ang.max() < 2.0, (m, pos.max(), ang.max())
    assert main(["process", str(out), "--out", str(tmp_path / "run")]) == 0


def test_record_refuses_bad_input(tmp_path: Path, capsys) -> None:
    bad = tmp_path / "not_a_video.mp4"
    bad.write_bytes(b"\\x00" * 100)
    assert main(["record", "--video", str(bad), "--out", str(tmp_path / "r")]) == 2
    assert "not a video" in capsys.readouterr().err and not (tmp_path / "r").exists()
    assert main(["record", "--out", str(tmp_path / "r")]) == 2  # no source
    assert "--video FILE, --camera INDEX or --realsense FILE" in capsys.readouterr().err
    calib = tmp_path / "c.json"
    calib.write_text('{"camera_matrix": [[1, 0], [0, 1]], "width": 10, "height": 10}')
    video = tmp_path / "missing.mp4"
    assert main(["record", "--video", str(video), "--calibration", str(calib), "--out", "x"]) == 2
    assert "camera_matrix must be 3 x 3" in capsys.readouterr().err


def test_ctrl_c_ends_a_live_recording_with_everything_so_far_kept(tmp_path: Path) -> None:
    from handlfd.capture.record import Camera, draw_overlay, record_frames

    K = camera_matrix()
    C_T_W = invert_transform(look_at_table())
    photo = cv2.imread(str(PHOTO))

    def live():  # type: ignore[no-untyped-def]
        for i in range(1000):
            if i == 20:
                raise KeyboardInterrupt  # the user presses Ctrl-C
            frame = render_markers(
                table_image(), {m: C_T_W @ T for m, T in table_scene(i, N).items()}, K
            )
            frame[245:469, 400:624] = photo
            yield i / 30, frame

    out = tmp_path / "live"
    out.mkdir()
    shown = []

    def on_frame(frame, markers, hand):  # type: ignore[no-untyped-def]
        shown.append(draw_overlay(frame, markers, hand, Camera(K, np.zeros(5), 640, 480, "test")))
        return True

    meta = record_frames(
        live(),
        out,
        size=(640, 480),
        camera=Camera(K, np.zeros(5), 640, 480, "t"),
        source={"source": "test"},
        on_frame=on_frame,
    )
    assert meta["interrupted"] and meta["frames"] == 20
    rec = read_recording(out)
    assert rec.n_hand_samples == 20 and np.isfinite(rec.frame_p[:, 0, 0]).all()
    # The preview marks what is seen: green outlines on the markers, the hand's skeleton.
    assert len(shown) == 20 and np.any(shown[0] != render_markers(table_image(), {}, K))
