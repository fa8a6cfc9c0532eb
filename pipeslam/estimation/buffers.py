"""Append-only numpy buffers for streaming estimators.

A mission arrives one message at a time; estimators keep per-sample series
(times, positions, orientations) that grow by amortised doubling instead of
re-allocating on every append, and are read back as plain array views.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, DTypeLike, NDArray

__all__ = ["GrowingArray"]


class GrowingArray:
    """A (N, *shape) array that grows by appending rows; ``.view`` is the filled part."""

    def __init__(
        self, shape: tuple[int, ...] = (), dtype: DTypeLike = np.float64, capacity: int = 256
    ):
        self._data = np.empty((capacity, *shape), dtype=dtype)
        self._n = 0

    def _reserve(self, n: int) -> None:
        """Room for ``n`` rows in all, doubling the capacity as often as needed."""
        if n <= self._data.shape[0]:
            return
        capacity = max(self._data.shape[0], 1)
        while capacity < n:
            capacity *= 2
        grown = np.empty((capacity, *self._data.shape[1:]), dtype=self._data.dtype)
        grown[: self._n] = self._data[: self._n]
        self._data = grown

    def append(self, row: ArrayLike) -> None:
        """Add one row of shape ``shape``."""
        self._reserve(self._n + 1)
        self._data[self._n] = row
        self._n += 1

    def extend(self, rows: ArrayLike) -> None:
        """Add rows (M, *shape) at once (M may be 0)."""
        rows = np.asarray(rows, dtype=self._data.dtype)
        m = rows.shape[0]
        self._reserve(self._n + m)
        self._data[self._n : self._n + m] = rows
        self._n += m

    @property
    def view(self) -> NDArray:
        return self._data[: self._n]

    def __len__(self) -> int:
        return self._n
