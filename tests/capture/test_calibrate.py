"""handlfd calibrate on rendered views of a chessboard and of a ChArUco board."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("cv2", reason="needs the capture extra (opencv-python)")

import cv2

from handlfd.capture.calibrate import charuco_board
from handlfd.capture.synthetic import camera_matrix, noisy, render_plane, table_image
from handlfd.cli import main
from handlfd.geometry import transform_from_Rp

K_TRUE = camera_matrix(640, 480, 55.0)


def _chessboard(cols: int, rows: int, px: int = 40) -> np.ndarray:
    """A chessboard print with (cols + 1) x (rows + 1) squares and a one-square margin."""
    img = np.full(((rows + 3) * px, (cols + 3) * px), 255, np.uint8)
    for r in range(rows + 1):
        for c in range(cols + 1):
            if (r + c) % 2 == 0:
                img[(r + 1) * px : (r + 2) * px, (c + 1) * px : (c + 2) * px] = 0
    return img


def _views(bitmap: np.ndarray, w_m: float, h_m: float, folder: Path, n: int = 10) -> list[Path]:
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(4)
    paths = []
    for i in range(n):
        R = Rotation.from_euler(
            "xyz", [np.pi + rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), rng.uniform(-0.3, 0.3)]
        ).as_matrix()
        z = rng.uniform(0.45, 0.6)
        T = transform_from_Rp(R, np.array([rng.uniform(-0.04, 0.04), rng.uniform(-0.03, 0.03), z]))
        img = noisy(render_plane(table_image(), bitmap, T, K_TRUE, w_m, h_m), rng)
        paths.append(folder / f"view{i}.png")
        cv2.imwrite(str(paths[-1]), img)
    return paths


def _check(out: Path) -> None:
    import json

    cal = json.loads(out.read_text())
    K = np.array(cal["camera_matrix"])
    assert abs(K[0, 0] / K_TRUE[0, 0] - 1) < 0.01 and abs(K[1, 1] / K_TRUE[1, 1] - 1) < 0.01
    assert abs(K[0, 2] - K_TRUE[0, 2]) < 4 and abs(K[1, 2] - K_TRUE[1, 2]) < 4
    assert cal["rms_px"] < 0.5 and (cal["width"], cal["height"]) == (640, 480)


def test_calibrate_from_chessboard_views(tmp_path: Path) -> None:
    square, cols, rows = 0.025, 9, 6
    views = _views(_chessboard(cols, rows), (cols + 3) * square, (rows + 3) * square, tmp_path)
    out = tmp_path / "calibration.json"
    assert main(["calibrate", *map(str, views), "--out", str(out)]) == 0
    _check(out)


def test_calibrate_from_charuco_views_and_too_few_views(tmp_path: Path, capsys) -> None:
    cols, rows, square = 7, 5, 0.03
    board = charuco_board(cols, rows, square, 0.022, "DICT_4X4_50")
    bitmap = board.generateImage((cols * 60, rows * 60), marginSize=0, borderBits=1)
    views = _views(bitmap, cols * square, rows * square, tmp_path)
    out = tmp_path / "calibration.json"
    args = ["calibrate", *map(str, views), "--board", "charuco", "--cols", "7", "--rows", "5"]
    assert main([*args, "--square", "0.03", "--marker", "0.022", "--out", str(out)]) == 0
    _check(out)
    # The wrong board size: not found, one clear error, nothing written.
    wrong = tmp_path / "wrong.json"
    assert main(["calibrate", *map(str, views), "--cols", "5", "--out", str(wrong)]) == 2
    assert "found in 0 of 10 images" in capsys.readouterr().err and not wrong.exists()
