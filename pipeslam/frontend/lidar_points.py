"""Rigid transforms and row norms of point arrays, without BLAS threads.

``p @ R.T`` (as :func:`pipeslam.geometry.transform_points` computes it)
goes to OpenBLAS's ``dgemm``, which splits a large (N, 3) × (3, 3) product
over threads: on a busy 2-core machine the threads wait for each other and
one keyframe's 76 000 points cost 3–30 ms of CPU instead of 1–2.  numpy's
own ``einsum`` loop (no ``optimize``) runs in the calling thread; below
``_BLAS_ROWS`` points (where OpenBLAS stays on one thread) ``dgemm`` is the
faster of the two.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["row_norms", "transform"]

FloatArray = NDArray[np.float64]
_BLAS_ROWS = 10_000


def transform(T_a_b: NDArray, points_b: NDArray) -> FloatArray:
    """``p_a = R p_b + t`` for points (N, 3) in frame b and ``T_a_b`` (4, 4); returns (N, 3)."""
    T = np.asarray(T_a_b, dtype=float)
    p = np.asarray(points_b, dtype=float)
    if len(p) < _BLAS_ROWS:
        return p @ T[:3, :3].T + T[:3, 3]
    return np.einsum("ij,kj->ik", p, T[:3, :3]) + T[:3, 3]


def row_norms(v: NDArray) -> FloatArray:
    """Euclidean norm of each row of ``v`` (N, 3), shape (N,)."""
    return np.sqrt(np.einsum("ij,ij->i", v, v))
