"""Fiducial markers (ArUco) in camera images: detection and pose, with OpenCV.

Per image: ``cv2.aruco.ArucoDetector`` with AprilTag-style corner refinement (edges
fitted by lines; 1 mm median at 0.65 m where OpenCV's SUBPIX gave 4.5 mm, biased), then
``cv2.solvePnP`` with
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
    try:
        import cv2
    except ImportError:
        raise HandlfdError(
            "markers need OpenCV: pip install 'handlfd[capture]' (opencv-python)."
        ) from None
    return cv2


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


@dataclass
class MarkerDetector:
    """Detect markers and estimate their poses in images of a calibrated camera."""

    camera_matrix: FloatArray
    dist_coeffs: FloatArray = field(default_factory=lambda: np.zeros(5))
    marker_size_m: float = DEFAULT_MARKER_SIZE_M
    dictionary: str = DEFAULT_DICTIONARY
    max_id: int = 7  # the recording format has markers 0..7

    def __post_init__(self) -> None:
        cv2 = _cv2()
        params = cv2.aruco.DetectorParameters()
        # Measured on rendered 5 cm markers 0.55-0.75 m away (30 poses, sensor noise):
        # position error median / max NONE 13.0 / 23.8 mm, SUBPIX 4.5 / 16.1 (its corners
        # sit ~0.45 px inside: the marker looks small, too far), CONTOUR 14.1 / 24.4,
        # APRILTAG 1.1 / 4.5 mm.
        params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_APRILTAG
        self._detector = cv2.aruco.ArucoDetector(aruco_dictionary(self.dictionary), params)
        self._object = marker_corners(self.marker_size_m)

    def detect(self, image: NDArray[np.uint8]) -> dict[int, tuple[FloatArray, FloatArray]]:
        """``{id: (T_cam_marker (4, 4), corners (4, 2) [px])}`` of the markers seen."""
        cv2 = _cv2()
        gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        corners, ids, _ = self._detector.detectMarkers(gray)
        out: dict[int, tuple[FloatArray, FloatArray]] = {}
        if ids is None:
            return out
        for c, i in zip(corners, ids.ravel(), strict=True):
            mid = int(i)
            if not 0 <= mid <= self.max_id or mid in out:
                continue
            px = c.reshape(4, 2).astype(np.float64)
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
