"""Correspondences and normal equations of the pipe ICP (:mod:`pipeslam.frontend.registration`).

A source point is matched to its nearest target point of the same label
within the gate; a target point on a fitted cylinder stands for the cylinder
itself (the moved source point's projection on it and its radial direction).
Residuals ``r_i = n_iᵀ (T p_i − q_i) − dR_c`` (``dR_c`` the radius offset of
cylinder ``c``, zero off the cylinders) and their Jacobian for ``T · Exp(δ)``,
``δ = [ω, v]`` in ``[rx ry rz tx ty tz]``: ``J_i = [p_i × a_i, a_i, −e_c]``,
``a_i = Rᵀ n_i``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from pipeslam.errors import EstimationError, InputError
from pipeslam.frontend.lidar_points import transform

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class _Surfaces:
    """Target points on cylinders: ``index`` (M,) row of ``cylinders`` (K, 7) or −1."""

    index: NDArray[np.int64]
    cylinders: FloatArray
    covariances: FloatArray

    @staticmethod
    def check(
        index: NDArray | None,
        cylinders: NDArray | None,
        n_target: int,
        covariances: NDArray | None = None,
    ) -> _Surfaces:
        if index is None or cylinders is None:
            return _Surfaces(
                np.full(n_target, -1, dtype=np.int64), np.zeros((0, 7)), np.zeros((0, 7, 7))
            )
        idx = np.asarray(index, dtype=np.int64)
        cyl = np.asarray(cylinders, dtype=float)
        if idx.shape != (n_target,):
            raise InputError(f"cylinder_index: expected shape ({n_target},), got {idx.shape}")
        if cyl.ndim != 2 or cyl.shape[1] != 7:
            raise InputError(f"cylinders: expected shape (K, 7), got {cyl.shape}")
        if idx.size and (idx.max() >= len(cyl) or idx.min() < -1):
            raise InputError(f"cylinder_index: values must lie in [-1, {len(cyl) - 1}]")
        cov = np.zeros((len(cyl), 7, 7)) if covariances is None else np.asarray(covariances)
        if cov.shape != (len(cyl), 7, 7):
            raise InputError(
                f"cylinder_covariances: expected shape ({len(cyl)}, 7, 7), got {cov.shape}"
            )
        return _Surfaces(idx, cyl, cov)


@dataclass(frozen=True, slots=True)
class _Target:
    """Target points, normals, cylinders, and one KD-tree per label (with the rows it holds)."""

    points: FloatArray
    normals: FloatArray
    surfaces: _Surfaces
    trees: dict[int, tuple[cKDTree, NDArray[np.int64]]]

    @staticmethod
    def build(
        points: FloatArray, normals: FloatArray, surfaces: _Surfaces, labels: NDArray[np.int64]
    ) -> _Target:
        trees = {}
        for label in np.unique(labels):
            rows = np.flatnonzero(labels == label)
            trees[int(label)] = (cKDTree(points[rows], balanced_tree=False), rows)
        return _Target(points, normals, surfaces, trees)


def _check_labels(labels: NDArray | None, n: int, name: str) -> NDArray[np.int64]:
    if labels is None:
        return np.zeros(n, dtype=np.int64)
    out = np.asarray(labels, dtype=np.int64)
    if out.shape != (n,):
        raise InputError(f"{name}: expected shape ({n},), got {out.shape}")
    return out


@dataclass(frozen=True, slots=True)
class _Matches:
    """Correspondences: source ``p`` (K, 3), target point ``q`` and normal ``n`` (K, 3), ``cylinder`` (K,)."""

    p: FloatArray
    q: FloatArray
    n: FloatArray
    cylinder: NDArray[np.int64]


def _nearest(
    src: FloatArray,
    labels: NDArray[np.int64],
    target: _Target,
    T: FloatArray,
    max_correspondence_m: float,
) -> NDArray[np.int64]:
    """Row (N,) of each moved source point's nearest target point of its label in the gate, −1 for none."""
    moved = transform(T, src)
    idx = np.full(len(src), -1)
    for label, (tree, rows) in target.trees.items():
        mine = np.flatnonzero(labels == label)
        dist, near = tree.query(moved[mine], distance_upper_bound=max_correspondence_m)
        ok = np.isfinite(dist)
        idx[mine[ok]] = rows[near[ok]]
    if np.count_nonzero(idx >= 0) < 7:
        raise EstimationError(
            f"registration: only {int(np.count_nonzero(idx >= 0))} correspondences within "
            f"{max_correspondence_m} m, cannot estimate 6 degrees of freedom"
        )
    return idx


def _matches(src: FloatArray, idx: NDArray[np.int64], target: _Target, T: FloatArray) -> _Matches:
    """The correspondences of the source points with a target row ``idx`` (≥ 0) at the pose ``T``.

    The target point and normal are the target row's, or for a row on a
    cylinder the moved source point's projection on that cylinder (at its
    fitted radius) and its radial direction.
    """
    found = idx >= 0
    rows = idx[found]
    q, n = target.points[rows], target.normals[rows]
    cyl = target.surfaces.index[rows]
    on = cyl >= 0
    if on.any():
        c = target.surfaces.cylinders[cyl[on]]
        rel = transform(T, src[found][on]) - c[:, :3]
        axial = np.einsum("ij,ij->i", rel, c[:, 3:6])
        radial = rel - axial[:, None] * c[:, 3:6]
        radial /= np.maximum(np.linalg.norm(radial, axis=1, keepdims=True), 1e-12)
        q, n = q.copy(), n.copy()
        q[on] = c[:, :3] + axial[:, None] * c[:, 3:6] + c[:, 6:7] * radial
        n[on] = radial
    return _Matches(src[found], q, n, cyl)


def _correspondences(
    src: FloatArray,
    labels: NDArray[np.int64],
    target: _Target,
    T: FloatArray,
    max_correspondence_m: float,
) -> _Matches:
    """Source points with their nearest target point (:func:`_nearest`) and its surface (:func:`_matches`)."""
    return _matches(src, _nearest(src, labels, target, T, max_correspondence_m), target, T)


def _normal_equations(
    m: _Matches, T: FloatArray, dR: FloatArray, robust_kernel_m: float
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """Residuals r, Tukey weights w, Jacobian J (K, 6 + C), ``H = JᵀWJ`` and ``g = JᵀWr``.

    Parameters: the pose perturbation ``δ`` (6) and the radius offsets ``dR``
    (C,) of the target cylinders; ``r_i = n_iᵀ (T p_i − q_i) − dR_c`` for a
    point on cylinder ``c``, whose Jacobian column is −1.
    """
    on = m.cylinder >= 0
    r = np.einsum("ij,ij->i", m.n, transform(T, m.p) - m.q)
    r[on] -= dR[m.cylinder[on]]
    w = np.clip(1.0 - (r / robust_kernel_m) ** 2, 0.0, None) ** 2
    a = m.n @ T[:3, :3]  # rows a_i = Rᵀ n_i
    E = np.zeros((len(r), len(dR)))
    E[np.flatnonzero(on), m.cylinder[on]] = -1.0
    J = np.hstack([np.cross(m.p, a), a, E])
    Jw = J * w[:, None]
    return r, w, J, Jw.T @ J, Jw.T @ r


def _check_weight(w: FloatArray, n_correspondences: int) -> None:
    if w.sum() <= 6.0:
        raise EstimationError(
            f"registration: only {n_correspondences} correspondences within the gate "
            f"(weight {w.sum():.1f}), cannot estimate 6 degrees of freedom"
        )
