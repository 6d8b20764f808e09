"""Fiducial markers (ArUco) in camera images: detection and pose, with OpenCV.

Per image: ``cv2.aruco.ArucoDetector`` finds the markers, handlfd refines their corners by
fitting a line to each edge (:func:`refine_corners`; OpenCV's SUBPIX corners were biased
0.45 px inwards, 4.5 mm median at 0.65 m), then ``cv2.solvePnP`` with
``SOLVEPNP_IPPE_SQUARE`` on the marker's four corners. The marker frame is the recording
format's: origin at the marker centre, z out of its face, x to the right and y up as the
marker is printed; poses are c_T_o in the camera's optical frame (x right, y down, z
forward).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from handlfd.errors import HandlfdError

FloatArray = NDArray[np.float64]
DEFAULT_DICTIONARY = "DICT_4X4_50"
DEFAULT_MARKER_SIZE_M = 0.05


def _cv2() -> Any:
    from handlfd.extras import require

    return require("cv2", "capture", "markers")


def aruco_dictionary(name: str) -> Any:
    """The OpenCV ArUco dictionary called ``name`` (e.g. DICT_4X4_50), or a clear error."""
    cv2 = _cv2()
    code = getattr(cv2.aruco, name, None)
    if not isinstance(code, int) or not name.startswith("DICT_"):
        known = sorted(n for n in dir(cv2.aruco) if n.startswith("DICT_"))
        raise HandlfdError(f"unknown marker dictionary {name!r}; known: {', '.join(known)}.")
    return cv2.aruco.getPredefinedDictionary(code)


def marker_corners(size_m: float) -> FloatArray:
    """The four corners (4, 3) in the marker frame, in ArUco's order (top-left first)."""
    h = size_m / 2
    return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])


def refine_corners(gray: NDArray[np.float32], corners: FloatArray, samples: int = 24) -> FloatArray:
    """Sub-pixel corners (4, 2) of a marker's outer square: each edge is sampled across
    (bilinear), its sub-pixel position taken where the intensity gradient peaks (parabola),
    a line fitted through those points; corners are where neighbouring lines meet."""
    from scipy.ndimage import map_coordinates

    c = np.asarray(corners, dtype=np.float64)
    offsets = np.arange(-3.0, 3.0001, 0.25)
    lines = []
    for k in range(4):
        a, b = c[k], c[(k + 1) % 4]
        length = float(np.linalg.norm(b - a))
        if length < 4.0:
            return c
        u = (b - a) / length
        n = np.array([-u[1], u[0]])
        s = np.linspace(0.15, 0.85, samples)[:, None]
        base = a + s * (b - a)  # (S, 2)
        pts = base[:, None, :] + offsets[None, :, None] * n  # (S, O, 2) x, y
        prof = map_coordinates(gray, [pts[..., 1].ravel(), pts[..., 0].ravel()], order=1)
        prof = prof.reshape(pts.shape[:2])
        # Across the edge, inwards: from the white quiet zone to the black border. The step
        # nearest the detected edge wins (a border's inner edge can be 4 px away at a slant).
        grad = -np.gradient(prof, axis=1)
        score = np.maximum(grad, 0.0) * np.exp(-0.5 * (offsets / 1.5) ** 2)
        j = np.clip(np.argmax(score, axis=1), 1, offsets.size - 2)
        g0, g1, g2 = (grad[np.arange(samples), j + d] for d in (-1, 0, 1))
        denom = g0 - 2 * g1 + g2
        safe = np.abs(denom) > 1e-9
        delta = np.divide(0.5 * (g0 - g2), denom, out=np.zeros_like(denom), where=safe)
        edge = base + ((offsets[j] + np.clip(delta, -1, 1) * 0.25)[:, None] * n)
        centre = edge.mean(axis=0)
        _, _, vt = np.linalg.svd(edge - centre)
        lines.append((centre, vt[0]))
    out = np.empty((4, 2))
    for k in range(4):  # corner k is where edge k-1 (into it) meets edge k (out of it)
        (p1, d1), (p2, d2) = lines[k - 1], lines[k]
        A = np.column_stack([d1, -d2])
        if abs(np.linalg.det(A)) < 1e-9:
            return c
        t = np.linalg.solve(A, p2 - p1)
        out[k] = p1 + t[0] * d1
    return out if np.all(np.linalg.norm(out - c, axis=1) < 3.0) else c


@dataclass
class MarkerDetector:
    """Detect markers and estimate their poses in images of a calibrated camera."""

    camera_matrix: FloatArray
    dist_coeffs: FloatArray = field(default_factory=lambda: np.zeros(5))
    marker_size_m: float = DEFAULT_MARKER_SIZE_M
    dictionary: str = DEFAULT_DICTIONARY
    max_id: int = 7  # the recording format has markers 0..7
    corners: str = "lines"  # "lines" (refine_corners) or "subpix" (OpenCV's, for comparison)

    def __post_init__(self) -> None:
        cv2 = _cv2()
        params = cv2.aruco.DetectorParameters()
        # Corners: OpenCV finds the quads, handlfd fits a line to each edge (see
        # refine_corners). Measured on rendered 5 cm markers 0.55-0.75 m away (30 poses,
        # sensor noise), position error median / max: OpenCV's NONE 13.0 / 23.8 mm, SUBPIX
        # 4.5 / 16.1 (its corners sit ~0.45 px inside: the marker looks small, too far),
        # CONTOUR 14.1 / 24.4, APRILTAG 1.1 / 4.5 but 68 ms per 640x480 frame.
        if self.corners not in ("lines", "subpix"):
            raise HandlfdError(f"corners must be lines or subpix, not {self.corners!r}.")
        params.cornerRefinementMethod = (
            cv2.aruco.CORNER_REFINE_NONE
            if self.corners == "lines"
            else cv2.aruco.CORNER_REFINE_SUBPIX
        )
        self._detector = cv2.aruco.ArucoDetector(aruco_dictionary(self.dictionary), params)
        self._object = marker_corners(self.marker_size_m)

    def detect(self, image: NDArray[np.uint8]) -> dict[int, tuple[FloatArray, FloatArray]]:
        """``{id: (T_cam_marker (4, 4), corners (4, 2) [px])}`` of the markers seen."""
        cv2 = _cv2()
        gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        corners, ids, _ = self._detector.detectMarkers(gray)
        image_f = gray.astype(np.float32)
        out: dict[int, tuple[FloatArray, FloatArray]] = {}
        if ids is None:
            return out
        for c, i in zip(corners, ids.ravel(), strict=True):
            mid = int(i)
            if not 0 <= mid <= self.max_id or mid in out:
                continue
            px = c.reshape(4, 2).astype(np.float64)
            if self.corners == "lines":
                px = refine_corners(image_f, px)
            ok, rvec, tvec = cv2.solvePnP(
                self._object,
                px,
                self.camera_matrix,
                self.dist_coeffs,
                flags=cv2.SOLVEPNP_IPPE_SQUARE,
            )
            if not ok:
                continue
            R, _ = cv2.Rodrigues(rvec)
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = R, tvec.ravel()
            out[mid] = (T, px)
        return out


__all__ = ["MarkerDetector", "aruco_dictionary", "marker_corners"]
