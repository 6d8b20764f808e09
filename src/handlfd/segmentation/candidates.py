"""Tier 1: segment point modelling (thesis 3.8.1) — over-segment with many criteria at once.

Candidate cuts come from every criterion that can mark a skill boundary:
the fingers closing or opening, the TCP starting or stopping to rise or fall,
hand-speed minima (zero-velocity crossings, Lin & Kulic 2013), the moving
object changing, an object starting or stopping to move, and the TCP
entering or leaving an object's proximity sphere. Tier 2 then keeps the
cuts that make the best skill sequence.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from handlfd.processing.pipeline import Demonstration
from handlfd.segmentation.peaks import find_peaks

FloatArray = NDArray[np.float64]

#: Candidates closer than this [s] merge into one.
MERGE_S = 0.12


@dataclass(frozen=True)
class Candidates:
    """Candidate cut indices into the demonstration's time base, with their sources."""

    index: NDArray[np.int64]  # sorted, first 0 and last T-1
    sources: tuple[frozenset[str], ...]

    def times(self, demo: Demonstration) -> FloatArray:
        return demo.t[self.index]


def _runs_edges(mask: NDArray[np.bool_], min_len: int = 1) -> list[int]:
    """Start and end indices of runs of True at least ``min_len`` long."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    out: list[int] = []
    for a, b in zip(starts, ends, strict=True):
        if b - a >= min_len:
            out += [int(a), int(b)]
    return out


def candidate_cuts(
    demo: Demonstration,
    *,
    proximity_m: float = 0.10,
    rise_speed: float = 0.02,
    min_run_s: float = 0.15,
) -> Candidates:
    """All candidate cuts of a demonstration.

    Parameters
    ----------
    proximity_m : float
        Radius [m] of the proximity sphere around each object.
    rise_speed : float
        Vertical TCP speed [m/s] above which the TCP rises (below minus: falls).
    min_run_s : float
        Rises, falls and finger motions shorter than this are ignored.
    """
    T = demo.t.size
    dt = float(demo.t[1] - demo.t[0])
    min_len = max(1, int(round(min_run_s / dt)))
    found: dict[int, set[str]] = {}

    def add(idx: list[int] | NDArray[np.int64], source: str) -> None:
        for i in idx:
            i = int(np.clip(i, 0, T - 1))
            found.setdefault(i, set()).add(source)

    vz = np.nan_to_num(demo.v_ref_tcp[:, 2])
    add(_runs_edges(vz > rise_speed, min_len), "rise")
    add(_runs_edges(vz < -rise_speed, min_len), "fall")
    da = np.gradient(np.nan_to_num(demo.aperture), dt)
    add(_runs_edges(da < -0.02, min_len), "closing")
    add(_runs_edges(da > 0.02, min_len), "opening")
    add(list(np.flatnonzero(np.diff(demo.grip_closed.astype(np.int8))) + 1), "grip")
    speed = np.nan_to_num(np.linalg.norm(demo.v_ref_tcp, axis=1))
    minima = find_peaks(-speed, prominence=0.03, distance=max(1, int(0.2 / dt)))
    add(list(minima), "speed_minimum")
    moving = np.nan_to_num(demo.feature("moving_object")).astype(np.int64)
    add(list(np.flatnonzero(np.diff(moving)) + 1), "moving_object")
    for k in range(demo.object_ids.size):
        add(_runs_edges(demo.obj_speed[:, k] > 0.02, min_len), "object_motion")
        near = np.nan_to_num(demo.proximity[:, k], nan=np.inf) < proximity_m
        add(_runs_edges(near, min_len), "proximity")
    idx = np.array(sorted(found), dtype=np.int64)
    # Merge cuts closer than MERGE_S: keep the one with the most criteria.
    merged: list[int] = []
    merged_src: list[set[str]] = []
    gap = max(1, int(round(MERGE_S / dt)))
    for i in idx:
        if merged and i - merged[-1] < gap:
            if len(found[i]) > len(merged_src[-1]):
                merged[-1] = int(i)
            merged_src[-1] |= found[i]
            continue
        merged.append(int(i))
        merged_src.append(set(found[i]))
    if not merged or merged[0] != 0:
        merged.insert(0, 0)
        merged_src.insert(0, {"start"})
    if merged[-1] != T - 1:
        if T - 1 - merged[-1] < gap:
            merged[-1] = T - 1
        else:
            merged.append(T - 1)
            merged_src.append({"end"})
    return Candidates(np.array(merged, dtype=np.int64), tuple(frozenset(s) for s in merged_src))


def candidate_recall(
    cuts: FloatArray, true_boundaries: FloatArray, tolerance_s: float = 0.3
) -> float:
    """Share of true boundaries with a candidate within ``tolerance_s``."""
    if true_boundaries.size == 0:
        return 1.0
    d = np.abs(true_boundaries[:, None] - cuts[None, :]).min(axis=1)
    return float(np.mean(d <= tolerance_s))
