"""Continuous-time hand and object motion built from minimum-jerk pieces.

A human reach is smooth and blends its parts: the hand starts travelling
towards the next object while it still rises, and descends while it
travels. Positions are therefore a *sum* of minimum-jerk displacements that
may overlap in time (Flash & Hogan 1985: each one a straight minimum-jerk
stroke; their superposition gives curved, via-point-like paths). A sum of
strokes that all move down keeps the height monotone, which is what the
segment definitions need (rises only in ``move_to`` / ``move_with``).

Orientation and aperture change in sequential minimum-jerk pieces.
Everything evaluates vectorised at arbitrary times.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from handlfd.geometry import transform_from_Rp

FloatArray = NDArray[np.float64]


def minimum_jerk(tau: FloatArray) -> FloatArray:
    """Minimum-jerk progress s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5, tau clipped to [0, 1]."""
    tau = np.clip(tau, 0.0, 1.0)
    return tau**3 * (10.0 + tau * (-15.0 + 6.0 * tau))


def _progress(t: FloatArray, t0: float, t1: float) -> FloatArray:
    return minimum_jerk((t - t0) / max(t1 - t0, 1e-9))


@dataclass
class PositionTrack:
    """Start position plus overlapping minimum-jerk strokes ``(t0, t1, delta)``."""

    start: FloatArray
    strokes: list[tuple[float, float, FloatArray]] = field(default_factory=list)

    def add(self, t0: float, t1: float, delta: FloatArray) -> None:
        if t1 <= t0:
            raise ValueError(f"stroke must have t1 > t0, got {t0}, {t1}")
        self.strokes.append((t0, t1, np.asarray(delta, dtype=np.float64)))

    def final(self) -> FloatArray:
        """Where the hand is once every stroke has ended."""
        out = np.array(self.start, dtype=np.float64)
        for _, _, d in self.strokes:
            out = out + d
        return out

    def end_time(self) -> float:
        return max((t1 for _, t1, _ in self.strokes), default=0.0)

    def __call__(self, t: FloatArray) -> FloatArray:
        t = np.asarray(t, dtype=np.float64)
        out = np.broadcast_to(self.start, (*t.shape, 3)).copy()
        for t0, t1, d in self.strokes:
            out += _progress(t, t0, t1)[..., None] * d
        return out


@dataclass
class SequentialTrack:
    """A value that changes in non-overlapping minimum-jerk pieces ``(t0, t1, target)``."""

    start: FloatArray
    pieces: list[tuple[float, float, FloatArray]] = field(default_factory=list)

    def add(self, t0: float, t1: float, target: FloatArray) -> None:
        if self.pieces and t0 < self.pieces[-1][1] - 1e-9:
            raise ValueError("pieces of a sequential track must not overlap")
        if t1 <= t0:
            raise ValueError(f"piece must have t1 > t0, got {t0}, {t1}")
        self.pieces.append((t0, t1, np.asarray(target, dtype=np.float64)))

    def final(self) -> FloatArray:
        return self.pieces[-1][2] if self.pieces else np.asarray(self.start)

    def free_at(self) -> float:
        return self.pieces[-1][1] if self.pieces else 0.0

    def _segments(self) -> list[tuple[float, float, FloatArray, FloatArray]]:
        segs = []
        prev = np.asarray(self.start, dtype=np.float64)
        for t0, t1, target in self.pieces:
            segs.append((t0, t1, prev, target))
            prev = target
        return segs


class ScalarTrack(SequentialTrack):
    """E.g. the aperture [m]."""

    def __call__(self, t: FloatArray) -> FloatArray:
        t = np.asarray(t, dtype=np.float64)
        out = np.full(t.shape, float(self.start))
        for t0, t1, a, b in self._segments():
            m = t >= t0
            out[m] = a + _progress(t[m], t0, t1) * (b - a)
        return out


class RotationTrack(SequentialTrack):
    """Orientation as rotation matrices, slerped with minimum-jerk timing."""

    def __call__(self, t: FloatArray) -> FloatArray:
        t = np.asarray(t, dtype=np.float64)
        out = np.broadcast_to(self.start, (*t.shape, 3, 3)).copy()
        for t0, t1, Ra, Rb in self._segments():
            m = t >= t0
            if not np.any(m):
                continue
            rv = Rotation.from_matrix(Ra.T @ Rb).as_rotvec()
            s = _progress(t[m], t0, t1)
            out[m] = Ra @ Rotation.from_rotvec(s[:, None] * rv).as_matrix()
        return out


@dataclass
class ObjectTrack:
    """Pose of one object over time: resting, carried by the hand, or gliding.

    Pieces start at their time and last until the next piece:
    ``("rest", t0, T_ref_obj)``, ``("held", t0, T_tcp_obj)``,
    ``("glide", t0, (t1, T_ref_start, delta_xy, dyaw))``.
    """

    initial: FloatArray
    pieces: list[tuple[str, float, object]] = field(default_factory=list)

    def rest(self, t0: float, T_ref_obj: FloatArray) -> None:
        self.pieces.append(("rest", t0, np.asarray(T_ref_obj)))

    def held(self, t0: float, T_tcp_obj: FloatArray) -> None:
        self.pieces.append(("held", t0, np.asarray(T_tcp_obj)))

    def glide(
        self,
        t0: float,
        t1: float,
        T_start: FloatArray,
        delta_xy: FloatArray,
        dyaw: float,
        pivot_xy: FloatArray | None = None,
    ) -> None:
        pivot = T_start[:2, 3] if pivot_xy is None else np.asarray(pivot_xy)
        self.pieces.append(
            ("glide", t0, (t1, np.asarray(T_start), np.asarray(delta_xy), dyaw, pivot))
        )

    def __call__(self, t: FloatArray, T_ref_tcp: FloatArray) -> FloatArray:
        """Poses (n, 4, 4) at times ``t`` (n,), given the hand poses at those times."""
        t = np.asarray(t, dtype=np.float64)
        out = np.broadcast_to(self.initial, (*t.shape, 4, 4)).copy()
        for i, (kind, t0, data) in enumerate(self.pieces):
            t_next = self.pieces[i + 1][1] if i + 1 < len(self.pieces) else np.inf
            m = (t >= t0) & (t < t_next)
            if not np.any(m):
                continue
            if kind == "rest":
                out[m] = data
            elif kind == "held":
                out[m] = T_ref_tcp[m] @ data
            else:
                t1, T_start, delta, dyaw, pivot = data
                s = _progress(t[m], t0, t1)
                ang = s * dyaw
                c, sn = np.cos(ang), np.sin(ang)
                Rz = np.zeros((s.size, 3, 3))
                Rz[:, 0, 0], Rz[:, 0, 1], Rz[:, 1, 0], Rz[:, 1, 1], Rz[:, 2, 2] = c, -sn, sn, c, 1
                R = Rz @ T_start[:3, :3]
                rel = T_start[:3, 3] - np.array([pivot[0], pivot[1], T_start[2, 3]])
                p = np.einsum("nij,j->ni", Rz, rel) + np.array([pivot[0], pivot[1], T_start[2, 3]])
                p[:, :2] += s[:, None] * delta
                out[m] = transform_from_Rp(R, p)
        return out
