"""Samples as they arrive, kept in time order: the online segmenter's streams."""

from __future__ import annotations

import bisect
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass
class Rows:
    """The rows of one stream in time order (a late row where it belongs), by a key each."""

    key: list[float] = field(default_factory=list)
    cols: list[list[FloatArray]] = field(default_factory=list)

    def add(self, key: float, *arrays: FloatArray) -> None:
        i = bisect.bisect_right(self.key, key)  # after the rows of the same key
        self.key.insert(i, key)
        self.cols.insert(i, list(arrays))

    def first_at(self, t: float) -> int:
        """The first row whose key is ``t`` or later."""
        return bisect.bisect_left(self.key, t)

    def stacked(self, shapes: Sequence[tuple[int, ...]], start: int = 0) -> list[FloatArray]:
        """Each column of the rows from ``start`` on, stacked."""
        rows = self.cols[start:]
        if not rows:
            return [np.zeros((0, *s)) for s in shapes]
        return [np.stack([r[c] for r in rows]) for c in range(len(shapes))]


def row_key(t: FloatArray, default: float) -> float:
    """Where a marker row belongs in time: its earliest observed block."""
    seen = t[np.isfinite(t)]
    return float(seen.min()) if seen.size else default
