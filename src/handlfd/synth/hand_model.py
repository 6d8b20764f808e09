"""A kinematic right hand with 21 keypoints in the MediaPipe order.

Bone lengths are constant (as in a real hand; processing uses that to find
estimator "deformations"). One grip parameter ``u`` in [0, 1] flexes the
index finger and opposes the thumb from a wide-open pinch (u = 0) to the
fingertips touching (u = 1); the other fingers curl along. The aperture
|index tip - thumb tip| decreases monotonically with ``u``, so any aperture
in the hand's range maps to one posture.

Palm frame ``P`` (origin at the wrist): x towards the fingers, y towards the
thumb, z out of the back of the hand; fingers flex towards -z.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from handlfd.geometry import invert_transform, transform_from_Rp
from handlfd.mapping.hand_frame import tcp_frame_from_keypoints

FloatArray = NDArray[np.float64]

_DEG = np.pi / 180.0

# Finger base (MCP) positions [m] in the palm frame for a hand of scale 1.
_MCP = {
    "index": (0.086, 0.024, 0.0),
    "middle": (0.090, 0.002, 0.0),
    "ring": (0.084, -0.018, -0.002),
    "pinky": (0.074, -0.036, -0.004),
}
# Proximal, middle, distal phalanx lengths [m].
_BONES = {
    "index": (0.046, 0.027, 0.022),
    "middle": (0.050, 0.030, 0.024),
    "ring": (0.047, 0.029, 0.023),
    "pinky": (0.038, 0.022, 0.021),
}
_SPLAY_DEG = {"index": 6.0, "middle": 0.0, "ring": -7.0, "pinky": -15.0}
# Flexion (MCP, PIP, DIP) [deg] at u = 0 (open pinch) and u = 1 (tips touching).
_INDEX_FLEX = ((18.0, 12.0, 6.0), (53.2, 43.4, 23.6))
_OTHER_FLEX = ((28.0, 30.0, 15.0), (70.0, 75.0, 40.0))
# Thumb: CMC position, bone lengths (metacarpal, proximal, distal).
_THUMB_CMC = (0.024, 0.024, -0.014)
_THUMB_BONES = (0.044, 0.033, 0.028)
# Thumb metacarpal direction (azimuth from x towards y, depression below the
# palm plane) and MCP / IP bend towards the index [deg], at u = 0 and u = 1.
_THUMB_OPEN = (62.0, 38.0, 8.0, 5.0)
_THUMB_CLOSED = (28.6, 50.3, 25.6, 27.0)


def _finger_chain(
    base: FloatArray, splay: float, lengths: tuple[float, float, float], flex: FloatArray
) -> FloatArray:
    """Joint positions (PIP, DIP, tip) of a finger; ``flex`` (n, 3) [rad] -> (n, 3, 3)."""
    cum = np.cumsum(flex, axis=1)
    c, s = np.cos(splay), np.sin(splay)
    d = np.stack([np.cos(cum) * c, np.cos(cum) * s, -np.sin(cum)], axis=-1)  # (n, 3, 3)
    steps = d * np.asarray(lengths)[None, :, None]
    return base[None, None, :] + np.cumsum(steps, axis=1)


def _thumb_chain(
    cmc: FloatArray, lengths: tuple[float, float, float], params: FloatArray
) -> FloatArray:
    """Thumb MCP, IP and tip; ``params`` (n, 4) = azimuth, depression, MCP bend, IP bend [rad]."""
    az, dep, b1, b2 = params.T
    # Metacarpal direction.
    d0 = np.stack([np.cos(dep) * np.cos(az), np.cos(dep) * np.sin(az), -np.sin(dep)], axis=-1)
    # Bending turns the thumb towards the index side (-y) within the plane
    # spanned by d0 and the horizontal normal towards the fingers.
    n = np.stack([np.sin(az), -np.cos(az), np.zeros_like(az)], axis=-1)

    def bend(d: FloatArray, angle: FloatArray) -> FloatArray:
        return np.cos(angle)[:, None] * d + np.sin(angle)[:, None] * n

    d1 = bend(d0, b1)
    d2 = bend(d0, b1 + b2)
    mcp = cmc[None, :] + lengths[0] * d0
    ip = mcp + lengths[1] * d1
    tip = ip + lengths[2] * d2
    return np.stack([mcp, ip, tip], axis=1)


@dataclass(frozen=True)
class HandModel:
    """A right hand of a given size.

    Parameters
    ----------
    scale : float
        Size relative to an average adult hand (1.0: index MCP-to-tip 9.5 cm).
    other_curl : float
        How much the middle, ring and pinky fingers curl along (0..1).
    """

    scale: float = 1.0
    other_curl: float = 0.6

    def keypoints_palm(self, u: FloatArray) -> FloatArray:
        """Keypoints [m] in the palm frame for grip parameters ``u`` (n,) -> (n, 21, 3)."""
        u = np.clip(np.atleast_1d(np.asarray(u, dtype=np.float64)), 0.0, 1.0)
        n = u.shape[0]
        s = self.scale
        kp = np.zeros((n, 21, 3))
        # 0 wrist at the origin.
        thumb = np.asarray(_THUMB_OPEN) + u[:, None] * (
            np.asarray(_THUMB_CLOSED) - np.asarray(_THUMB_OPEN)
        )
        cmc = np.asarray(_THUMB_CMC) * s
        kp[:, 1] = cmc
        kp[:, 2:5] = _thumb_chain(cmc, tuple(x * s for x in _THUMB_BONES), thumb * _DEG)
        for first, name in ((5, "index"), (9, "middle"), (13, "ring"), (17, "pinky")):
            base = np.asarray(_MCP[name]) * s
            open_, closed = _INDEX_FLEX if name == "index" else _OTHER_FLEX
            w = u if name == "index" else self.other_curl * u
            flex = np.asarray(open_) + w[:, None] * (np.asarray(closed) - np.asarray(open_))
            kp[:, first] = base
            kp[:, first + 1 : first + 4] = _finger_chain(
                base, _SPLAY_DEG[name] * _DEG, tuple(x * s for x in _BONES[name]), flex * _DEG
            )
        return kp

    def T_palm_tcp(self, u: FloatArray) -> FloatArray:
        """Pose of the hand (TCP) frame in the palm frame, (n, 4, 4)."""
        kp = self.keypoints_palm(u)
        p, R, _ = tcp_frame_from_keypoints(kp[:, 5], kp[:, 8], kp[:, 4])
        return transform_from_Rp(R, p)

    def aperture(self, u: FloatArray) -> FloatArray:
        """|index tip - thumb tip| [m] for grip parameters ``u``."""
        kp = self.keypoints_palm(u)
        return np.linalg.norm(kp[:, 8] - kp[:, 4], axis=-1)

    def aperture_range(self) -> tuple[float, float]:
        """(min, max) aperture [m] this hand can make."""
        a = self.aperture(np.array([1.0, 0.0]))
        return float(a[0]), float(a[1])

    def grip_from_aperture(self, aperture: FloatArray) -> FloatArray:
        """Grip parameter ``u`` giving each aperture (clipped to the hand's range)."""
        grid = np.linspace(0.0, 1.0, 801)
        a = self.aperture(grid)  # decreasing
        return np.interp(np.asarray(aperture, dtype=np.float64), a[::-1], grid[::-1])

    def keypoints_for_tcp(self, T_ref_tcp: FloatArray, aperture: FloatArray) -> FloatArray:
        """Keypoints [m] in the reference frame for TCP poses (n, 4, 4) and apertures (n,).

        The keypoints are placed so that the hand frame computed from them
        (:func:`~handlfd.mapping.tcp_frame_from_keypoints`) is exactly
        ``T_ref_tcp`` and |I - T| is the aperture.
        """
        u = self.grip_from_aperture(aperture)
        kp = self.keypoints_palm(u)
        p, R, _ = tcp_frame_from_keypoints(kp[:, 5], kp[:, 8], kp[:, 4])
        T_tcp_palm = invert_transform(transform_from_Rp(R, p))
        T_ref_palm = T_ref_tcp @ T_tcp_palm
        return np.einsum("nij,nkj->nki", T_ref_palm[:, :3, :3], kp) + T_ref_palm[:, None, :3, 3]
