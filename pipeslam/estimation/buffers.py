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

    def __init__(self, shape: tuple[int, ...] = (), dtype: DTypeLike = np.float64, capacity: int = 256):
        self._data = np.empty((capacity, *shape), dtype=dtype)
        self._n = 0

    def append(self, row: ArrayLike) -> None:
        if self._n == self._data.shape[0]:
            grown = np.empty((2 * self._data.shape[0], *self._data.shape[1:]), dtype=self._data.dtype)
            grown[: self._n] = self._data[: self._n]
            self._data = grown
        self._data[self._n] = row
        self._n += 1

    @property
    def view(self) -> NDArray:
        return self._data[: self._n]

    def __len__(self) -> int:
        return self._n
