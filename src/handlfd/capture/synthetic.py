"""Synthetic camera images with ArUco markers at known poses (tests and benchmarks).

A pinhole camera (no distortion) looks at a grey table; each marker is printed with a
white quiet zone and drawn by a perspective warp of its bitmap, anti-aliased (bilinear),
with a little sensor noise.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from handlfd.capture.markers import DEFAULT_DICTIONARY, _cv2, aruco_dictionary

FloatArray = NDArray[np.float64]


def camera_matrix(width: int = 640, height: int = 480, hfov_deg: float = 60.0) -> FloatArray:
    """A pinhole camera matrix with square pixels and the principal point at the centre."""
    f = 0.5 * width / np.tan(np.radians(hfov_deg) / 2)
    return np.array([[f, 0.0, width / 2], [0.0, f, height / 2], [0.0, 0.0, 1.0]])


def project(K: FloatArray, T: FloatArray, points: FloatArray) -> FloatArray:
    """Pixels (n, 2) of points (n, 3) given in the frame T (4, 4) of the camera frame."""
    p = points @ T[:3, :3].T + T[:3, 3]
    uv = p @ K.T
    return uv[:, :2] / uv[:, 2:3]


def render_markers(
    image: NDArray[np.uint8],
    markers: dict[int, FloatArray],
    K: FloatArray,
    *,
    size_m: float = 0.05,
    dictionary: str = DEFAULT_DICTIONARY,
    quiet: float = 0.25,
    bitmap_px: int = 240,
) -> NDArray[np.uint8]:
    """``image`` with each marker ``id`` drawn at pose ``T_cam_marker`` (white quiet zone of
    ``quiet`` x its size around it)."""
    cv2 = _cv2()
    d = aruco_dictionary(dictionary)
    out = image.copy()
    for mid, T in markers.items():
        inner = int(round(bitmap_px / (1 + 2 * quiet)))
        pad = (bitmap_px - inner) // 2
        bitmap = np.full((inner + 2 * pad, inner + 2 * pad), 255, np.uint8)
        bitmap[pad : pad + inner, pad : pad + inner] = cv2.aruco.generateImageMarker(
            d, int(mid), inner
        )
        side_m = size_m * bitmap.shape[0] / inner  # the printed square with its quiet zone
        centre_depth = T[2, 3] - 0.5 * side_m * float(np.abs(T[2, :2]).sum())
        if centre_depth <= 0.05:
            continue  # behind or at the camera
        out = render_plane(out, bitmap, T, K, side_m, side_m)
    return out


def render_plane(
    image: NDArray[np.uint8],
    bitmap: NDArray[np.uint8],
    T: FloatArray,
    K: FloatArray,
    width_m: float,
    height_m: float,
) -> NDArray[np.uint8]:
    """``image`` with a planar print (a grey ``bitmap`` spanning ``width_m`` x ``height_m``,
    centred on its frame's origin, x right, y up) at pose ``T_cam_plane``.

    Pixel centres sit at integer coordinates (OpenCV): the bitmap's outer edges are at -0.5
    and size - 0.5 (half a pixel off made markers 2 % small: 1 cm in depth).
    """
    cv2 = _cv2()
    hw, hh = width_m / 2, height_m / 2
    corners = np.array([[-hw, hh, 0.0], [hw, hh, 0.0], [hw, -hh, 0.0], [-hw, -hh, 0.0]])
    dst = project(K, T, corners).astype(np.float32)
    bh, bw = bitmap.shape[:2]
    src = np.array(
        [[-0.5, -0.5], [bw - 0.5, -0.5], [bw - 0.5, bh - 0.5], [-0.5, bh - 0.5]], np.float32
    )
    H = cv2.getPerspectiveTransform(src, dst)
    h, w = image.shape[:2]
    warped = cv2.warpPerspective(bitmap, H, (w, h), flags=cv2.INTER_LINEAR, borderValue=0)
    mask = (
        cv2.warpPerspective(
            np.full_like(bitmap, 255), H, (w, h), flags=cv2.INTER_LINEAR, borderValue=0
        ).astype(np.float32)
        / 255.0
    )
    if image.ndim == 3:
        warped = np.repeat(warped[..., None], 3, axis=2)
        mask = mask[..., None]
    return (image * (1 - mask) + warped * mask).astype(np.uint8)


def noisy(image: NDArray[np.uint8], rng: np.random.Generator, sigma: float = 2.0) -> Any:
    """Sensor noise: Gaussian, ``sigma`` grey levels."""
    noise = rng.normal(0.0, sigma, image.shape)
    return np.clip(image.astype(np.float64) + noise, 0, 255).astype(np.uint8)


def look_at_table(elevation_deg: float = 50.0, distance_m: float = 0.65) -> FloatArray:
    """world_T_cam of a camera ``distance_m`` from the table centre (the world origin, z up),
    looking at it from ``elevation_deg`` above the table, along +x."""
    e = np.radians(elevation_deg)
    eye = np.array([-distance_m * np.cos(e), 0.0, distance_m * np.sin(e)])
    z = -eye / np.linalg.norm(eye)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    T[:3, 3] = eye
    return T


def table_image(width: int = 640, height: int = 480, grey: int = 120) -> NDArray[np.uint8]:
    """A plain grey background (BGR)."""
    return np.full((height, width, 3), grey, np.uint8)
