"""Circles through ring points: a RANSAC circle and the algebraic (Kåsa) circle.

Used to start the per-frame pipe fit and to find the wall among reflections
and obstacles before any cylinder is known.  Points are 2-D (N, 2), the y–z
coordinates of ring points in the ring frame (m).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pipeslam.errors import EstimationError

__all__ = ["kasa_circle", "robust_circle"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def robust_circle(
    yz: ArrayLike, band_m: float, n_hypotheses: int = 64, seed: int = 0
) -> tuple[FloatArray, float, BoolArray]:
    """RANSAC circle through 2-D points (N, 2): centre (2,), radius, inliers (N,).

    Circles through ``n_hypotheses`` seeded random triplets are scored by the
    number of points within ``band_m`` of them; the best one's inliers are
    refitted algebraically (Kåsa: y² + z² = 2c_y y + 2c_z z + k).
    """
    yz = np.asarray(yz, dtype=float)
    n = yz.shape[0]
    if n < 3:
        raise EstimationError(f"ring fit: need at least 3 points for a circle, got {n}")
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, n, size=(n_hypotheses, 3))  # repeated indices give det = 0: skipped
    a, b, c = yz[idx[:, 0]], yz[idx[:, 1]], yz[idx[:, 2]]
    sa, sb, sc = (a * a).sum(1), (b * b).sum(1), (c * c).sum(1)
    det = 2.0 * (
        a[:, 0] * (b[:, 1] - c[:, 1])
        + b[:, 0] * (c[:, 1] - a[:, 1])
        + c[:, 0] * (a[:, 1] - b[:, 1])
    )
    ok = np.abs(det) > 1e-12
    det = np.where(ok, det, 1.0)
    cy = (sa * (b[:, 1] - c[:, 1]) + sb * (c[:, 1] - a[:, 1]) + sc * (a[:, 1] - b[:, 1])) / det
    cz = (sa * (c[:, 0] - b[:, 0]) + sb * (a[:, 0] - c[:, 0]) + sc * (b[:, 0] - a[:, 0])) / det
    centres = np.stack([cy, cz], axis=1)
    radii = np.linalg.norm(a - centres, axis=1)
    dev = np.abs(np.linalg.norm(yz[None, :, :] - centres[:, None, :], axis=2) - radii[:, None])
    score = np.where(ok, (dev < band_m).sum(axis=1), -1)
    inliers = dev[int(np.argmax(score))] < band_m
    if inliers.sum() < 3:
        raise EstimationError("ring fit: no circle found among the ring points")
    centre, radius = kasa_circle(yz[inliers])
    return centre, radius, inliers


def kasa_circle(yz: FloatArray) -> tuple[FloatArray, float]:
    """Algebraic circle fit y² + z² = 2c_y y + 2c_z z + k → centre (2,), radius."""
    A = np.column_stack([2.0 * yz, np.ones(yz.shape[0])])
    sol, *_ = np.linalg.lstsq(A, (yz**2).sum(1), rcond=None)
    centre = sol[:2]
    return centre, float(np.sqrt(max(sol[2] + centre @ centre, 0.0)))
