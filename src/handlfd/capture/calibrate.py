"""Camera intrinsics from images of a chessboard or a ChArUco board (OpenCV).

Chessboard: ``findChessboardCorners`` + ``cornerSubPix``; ChArUco: the board's markers
found by ``CharucoDetector`` give the chessboard corners with their ids (works with the
board partly out of view). Both feed ``calibrateCamera``; the result is
``calibration.json`` (``camera_matrix``, ``dist_coeffs``, ``width``, ``height``,
``rms_px``, the board) that ``handlfd record --calibration`` reads.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from handlfd.capture.markers import DEFAULT_DICTIONARY, _cv2, aruco_dictionary
from handlfd.errors import HandlfdError

FloatArray = NDArray[np.float64]
Board = Literal["chessboard", "charuco"]
MIN_VIEWS = 5


def charuco_board(cols: int, rows: int, square_m: float, marker_m: float, dictionary: str) -> Any:
    cv2 = _cv2()
    return cv2.aruco.CharucoBoard((cols, rows), square_m, marker_m, aruco_dictionary(dictionary))


def _check_sides(square_m: float, marker_m: float | None) -> None:
    """One sentence for a board side [m] that is no size, or a marker not inside its square."""
    for name, value in (("--square", square_m), ("--marker", marker_m)):
        if value is not None and not (np.isfinite(value) and 0.0 < value <= 1.0):
            raise HandlfdError(
                f"{name} must be the printed side in metres, above 0 and at most 1, not {value}."
            )
    if marker_m is not None and marker_m >= square_m:
        raise HandlfdError(
            f"--marker ({marker_m} m) must be smaller than --square ({square_m} m): a ChArUco "
            "marker sits inside its square."
        )


def calibrate(
    images: list[Path],
    *,
    board: Board = "chessboard",
    cols: int = 9,
    rows: int = 6,
    square_m: float = 0.025,
    marker_m: float | None = None,
    dictionary: str = DEFAULT_DICTIONARY,
) -> dict[str, Any]:
    """The calibration of the camera that took ``images`` (see the module docstring).

    ``cols`` x ``rows``: inner corners of a chessboard, squares of a ChArUco board.
    """
    _check_sides(square_m, marker_m)
    cv2 = _cv2()
    obj_points, img_points, used, size = [], [], [], None
    if board == "chessboard":
        grid = np.zeros((cols * rows, 3), np.float32)
        grid[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * square_m
    elif board == "charuco":
        cb = charuco_board(cols, rows, square_m, marker_m or 0.75 * square_m, dictionary)
        detector = cv2.aruco.CharucoDetector(cb)
    else:
        raise HandlfdError(f"--board must be chessboard or charuco, not {board!r}.")
    for path in images:
        img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        if img is None:
            raise HandlfdError(f"{path} is not an image OpenCV can read.")
        if size is None:
            size = img.shape[::-1]
        elif img.shape[::-1] != size:
            raise HandlfdError(
                f"{path} is {img.shape[1]} x {img.shape[0]}, the others {size[0]} x {size[1]}: "
                "calibrate one camera at one resolution."
            )
        if board == "chessboard":
            found, corners = cv2.findChessboardCorners(img, (cols, rows))
            if not found:
                continue
            criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-4)
            corners = cv2.cornerSubPix(img, corners, (5, 5), (-1, -1), criteria)
            obj_points.append(grid)
            img_points.append(corners)
        else:
            corners, ids, _, _ = detector.detectBoard(img)
            if ids is None or len(ids) < 6:
                continue
            obj, imgp = cb.matchImagePoints(corners, ids)
            obj_points.append(obj.astype(np.float32))
            img_points.append(imgp.astype(np.float32))
        used.append(path.name)
    if len(used) < MIN_VIEWS:
        raise HandlfdError(
            f"the {board} was found in {len(used)} of {len(images)} images; calibration needs "
            f"at least {MIN_VIEWS} views of it (check --cols/--rows: "
            + ("inner corners" if board == "chessboard" else "squares")
            + ", and show the whole board from several angles)."
        )
    rms, K, dist, _, _ = cv2.calibrateCamera(obj_points, img_points, size, None, None)
    return {
        "camera_matrix": np.asarray(K).round(6).tolist(),
        "dist_coeffs": np.asarray(dist).ravel().round(8).tolist(),
        "width": int(size[0]),
        "height": int(size[1]),
        "rms_px": round(float(rms), 4),
        "board": {
            "kind": board,
            "cols": cols,
            "rows": rows,
            "square_m": square_m,
            **(
                {"marker_m": marker_m or 0.75 * square_m, "dictionary": dictionary}
                if board == "charuco"
                else {}
            ),
        },
        "images": used,
    }


def write_calibration(calibration: dict[str, Any], path: Path) -> None:
    from handlfd.recording.csvtable import write_text_atomic

    write_text_atomic(path, json.dumps(calibration, indent=2) + "\n")
