"""Voxel centroids that stand for their points on a curved wall without biasing its radius.

A keyframe keeps one point per occupied voxel: the centroid ``c_v`` of its
``n_v`` measured points ``p_i`` (:func:`~pipeslam.frontend.lidar_preprocess.voxel_reduce`).
Fitting a cylinder to the centroids, one each, biases the radius twice:

* **counting**: on a wall of radius ``R`` the occupied voxels at an offset
  ``e`` from the wall grow as ``(R + e)/R`` where the noise band saturates the
  grid, so voxels outside the wall outnumber those inside and an unweighted fit
  reads the radius long (clean 300 mm pipe, 1 cm voxels: +15 µm; one random
  member per voxel instead of the centroid: +22 µm).  Weighting each centroid
  by its count removes it, and a centroid's noise is ``σ/√n_v`` anyway
  (independent returns), so :func:`centroid_sigma` does it through the noise
  model every fit already uses;
* **curvature**: the mean of points on an arc lies inside the arc,
  ``|mean qᵢ| = √(R² − tᵀCt)`` for points on the wall (``qᵢ`` the part of
  ``pᵢ − a`` across the axis, ``C`` their covariance, ``t`` the circumferential
  direction), about ``ℓ²/(24R)`` for a chord ``ℓ`` of the voxel
  (count-weighted 1 cm centroids: −10 µm).  :func:`centroids_at_mean_radius`
  moves each wall centroid along the radial direction to its points' mean
  radius ``ρ̄_v = mean |qᵢ|``, so that ``Σ_v n_v (ρ(c'_v) − R) = Σᵢ (|qᵢ| − R)``:
  the count-weighted residuals of the moved centroids sum to those of all
  measured points, for the axis used.  The axis only needs to be close (its
  error enters the move at second order).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from pipeslam.errors import InputError

__all__ = ["centroid_sigma", "centroids_at_mean_radius"]

FloatArray = NDArray[np.float64]


def centroid_sigma(point_sigma_m: FloatArray, counts: NDArray[np.int64]) -> FloatArray:
    """Radial 1σ (m) of voxel centroids, (M,): one return's ``σ`` over ``√n_v``.

    ``point_sigma_m`` (M,) the predicted noise of one return in the voxel;
    ``counts`` (M,) returns averaged into each centroid (≥ 1).
    """
    if np.shape(point_sigma_m) != np.shape(counts):
        raise InputError(
            f"centroid_sigma: point_sigma_m {np.shape(point_sigma_m)} and counts {np.shape(counts)} differ"
        )
    return np.asarray(point_sigma_m, dtype=float) / np.sqrt(np.maximum(counts, 1))


def centroids_at_mean_radius(
    centroids_base: FloatArray,
    voxel_of_point: NDArray[np.int64],
    points_base: FloatArray,
    axis_point_base: FloatArray,
    axis_direction_base: FloatArray,
) -> FloatArray:
    """Move each centroid radially to the mean distance of its points from the axis, (M, 3) m.

    Parameters
    ----------
    centroids_base : (M, 3) voxel centroids, base frame, m.
    voxel_of_point : (N,) the row of ``centroids_base`` each point belongs to;
        -1 for points whose voxel is not moved (e.g. not on the wall).
    points_base : (N, 3) the measured points, base frame, m.
    axis_point_base, axis_direction_base : (3,) a point of the fitted axis and
        its unit direction, base frame.

    Returns
    -------
    (M, 3) ``c'_v = a + s_v d + ρ̄_v q̂_v`` with ``s_v = (c_v − a)·d``, ``q̂_v``
    the unit part of ``c_v − a`` across the axis and ``ρ̄_v`` the mean of
    ``|qᵢ|`` over the voxel's points; rows with no point listed are returned
    unchanged.
    """
    c = np.asarray(centroids_base, dtype=float)
    p = np.asarray(points_base, dtype=float)
    inv = np.asarray(voxel_of_point)
    if c.ndim != 2 or c.shape[1] != 3 or p.ndim != 2 or p.shape[1] != 3 or inv.shape != (len(p),):
        raise InputError(
            f"centroids_at_mean_radius: expected (M, 3) centroids, (N, 3) points and (N,) rows, "
            f"got {c.shape}, {p.shape}, {inv.shape}"
        )
    a = np.asarray(axis_point_base, dtype=float)
    d = np.asarray(axis_direction_base, dtype=float)
    d = d / np.linalg.norm(d)
    used = inv >= 0
    rel = p[used] - a
    rho = np.linalg.norm(rel - np.outer(rel @ d, d), axis=1)
    m = len(c)
    counts = np.bincount(inv[used], minlength=m)
    rho_mean = np.bincount(inv[used], rho, minlength=m) / np.maximum(counts, 1)
    rel_c = c - a
    s = rel_c @ d
    across = rel_c - np.outer(s, d)
    rho_c = np.linalg.norm(across, axis=1)
    move = (counts > 0) & (rho_c > 0)
    out = c.copy()
    out[move] += across[move] * (rho_mean[move] / rho_c[move] - 1.0)[:, None]
    return out
