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
    """The rows of one stream in time order (a late row where it belongs), by a key each.

    The rows are kept in one growing array a column (its capacity doubled when full), so
    that the rows from a start on are a copy of a slice, not a stack of every row anew at
    each update (a late row shifts the rows after it by one).
    """

    key: list[float] = field(default_factory=list)
    _columns: list[FloatArray] = field(default_factory=list, repr=False)

    def add(self, key: float, *arrays: FloatArray) -> None:
        i = bisect.bisect_right(self.key, key)  # after the rows of the same key
        n = len(self.key)
        if not self._columns:
            self._columns = [np.empty((16, *np.shape(a))) for a in arrays]
        elif n == self._columns[0].shape[0]:
            self._columns = [np.concatenate([c, np.empty_like(c)]) for c in self._columns]
        for column, a in zip(self._columns, arrays, strict=True):
            if i < n:
                column[i + 1 : n + 1] = column[i:n]
            column[i] = a
        self.key.insert(i, key)

    def first_at(self, t: float) -> int:
        """The first row whose key is ``t`` or later."""
        return bisect.bisect_left(self.key, t)

    def stacked(self, shapes: Sequence[tuple[int, ...]], start: int = 0) -> list[FloatArray]:
        """Each column of the rows from ``start`` on (shapes: each column's row shape)."""
        n = len(self.key)
        if start >= n:
            return [np.zeros((0, *s)) for s in shapes]
        return [c[start:n].copy() for c in self._columns]


def row_key(t: FloatArray, default: float) -> float:
    """Where a marker row belongs in time: its earliest observed block."""
    seen = t[np.isfinite(t)]
    return float(seen.min()) if seen.size else default
