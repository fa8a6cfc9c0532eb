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

__all__ = ["rotation_angles", "rotation_vectors", "row_norms", "transform"]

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


def _vee_and_cosine(R: NDArray) -> tuple[FloatArray, FloatArray]:
    R = np.asarray(R, dtype=float)
    vee = 0.5 * np.stack(
        [R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]],
        axis=-1,
    )
    return vee, 0.5 * (R[..., 0, 0] + R[..., 1, 1] + R[..., 2, 2] - 1.0)


def rotation_angles(R: NDArray) -> FloatArray:
    """Rotation angles (K,) in [0, π] of rotation matrices (K, 3, 3): ``atan2(sin, cos)``.

    ``sin`` is the norm of the skew part ``½ vee(R − Rᵀ)`` and ``cos = (tr R − 1)/2``,
    accurate at small angles (where ``arccos`` of the trace is not).
    """
    vee, cosine = _vee_and_cosine(R)
    return np.arctan2(np.sqrt(np.sum(vee * vee, axis=-1)), cosine)


def rotation_vectors(R: NDArray) -> FloatArray:
    """Rotation vectors ``θ`` (K, 3) with ``Exp(θ) = R`` for rotations (K, 3, 3) below about 3 rad.

    ``θ = angle · vee / |vee|`` with ``vee = ½ vee(R − Rᵀ) = sin(angle) · axis``;
    cheaper than :func:`pipeslam.geometry.so3_log` (scipy) for the small
    rotations within a LiDAR frame, and as accurate there.  Near π the axis
    from the skew part is ill-conditioned: not for such rotations.
    """
    vee, cosine = _vee_and_cosine(R)
    sine = np.sqrt(np.sum(vee * vee, axis=-1))
    angle = np.arctan2(sine, cosine)
    scale = np.divide(angle, sine, out=np.ones_like(angle), where=sine > 1e-300)
    return vee * scale[..., None]
