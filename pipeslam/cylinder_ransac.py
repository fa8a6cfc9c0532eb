"""Cylinder hypotheses for a robust start: surface normals, then RANSAC on point+normal pairs.

Two surface points ``pᵢ, pⱼ`` with normals ``nᵢ, nⱼ`` fix the axis direction
``d = nᵢ × nⱼ / ‖nᵢ × nⱼ‖`` (both normals are perpendicular to the axis).
Each pair then gives two hypotheses of axis point and radius:

* the midpoint of the closest points of the two normal lines, and the mean
  distance of ``pᵢ, pⱼ`` to it (PCL's construction; needs good normals);
* an algebraic (Kåsa) circle fit ``x² + y² = 2ax + 2by + c`` to the
  neighbours of ``pᵢ`` projected on the plane perpendicular to ``d``, which
  only needs the direction (works on thin, noisy or quantised objects).

Hypotheses are scored on a random subset of points, by the median of ``|eᵢ|``
(least median, over half inliers) or by the MSAC cost ``Σ min(eᵢ², t²)``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from pipeslam.errors import EstimationError

__all__ = ["estimate_normals", "rank_cylinder_hypotheses", "ransac_cylinder"]

FloatArray = NDArray[np.float64]

_MIN_SINE = 0.2  # pairs whose normals are closer than ~11.5° give no direction
_CIRCLE_NEIGHBOURS = 48
_COARSE_POINTS = 400  # every hypothesis is scored on these first
_FINE_HYPOTHESES = 40  # the best ones are scored again on n_score points


def estimate_normals(
    points: ArrayLike, k: int = 16, at: ArrayLike | None = None, chunk: int = 50_000
) -> tuple[FloatArray, FloatArray]:
    """Surface normals by PCA of the ``k`` nearest neighbours.

    Parameters
    ----------
    points : array-like, shape (N, 3)
        The cloud the neighbours are taken from, m.
    k : int
        Neighbours per normal.
    at : array-like, shape (M, 3), optional
        Where to estimate (default: every point of ``points``).

    Returns
    -------
    normals : ndarray, shape (M, 3)
        Unit eigenvectors of the smallest eigenvalue of each neighbourhood's covariance
        (sign arbitrary).
    roughness : ndarray, shape (M,)
        ``sqrt(λ_min)`` of each neighbourhood, m: the local scatter off the tangent plane.
    """
    p = np.asarray(points, dtype=float)
    q = p if at is None else np.asarray(at, dtype=float)
    k = int(min(k, len(p)))
    _, idx = cKDTree(p).query(q, k=k)
    normals = np.empty((len(q), 3))
    roughness = np.empty(len(q))
    for start in range(0, len(q), chunk):  # chunks bound memory, each is vectorised
        nb = p[idx[start : start + chunk]]
        centred = nb - nb.mean(axis=1, keepdims=True)
        values, vectors = np.linalg.eigh(np.einsum("nki,nkj->nij", centred, centred) / k)
        normals[start : start + chunk] = vectors[:, :, 0]
        roughness[start : start + chunk] = np.sqrt(np.maximum(values[:, 0], 0.0))
    return normals, roughness


def _perpendicular_bases(d: FloatArray) -> FloatArray:
    """(H, 3, 2) unit vectors ``e₁, e₂`` perpendicular to each unit ``d`` (H, 3)."""
    helper = np.eye(3)[np.argmin(np.abs(d), axis=1)]
    e1 = np.cross(d, helper)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    return np.stack([e1, np.cross(d, e1)], axis=2)


def _pair_hypotheses(
    pi: FloatArray, pj: FloatArray, ni: FloatArray, nj: FloatArray, d: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Axis points and radii from the closest points of the two normal lines."""
    pi = pi - np.sum(pi * d, axis=1)[:, None] * d
    pj = pj - np.sum(pj * d, axis=1)[:, None] * d
    w = pi - pj
    b = np.sum(ni * nj, axis=1)
    dw, ew = np.sum(ni * w, axis=1), np.sum(nj * w, axis=1)
    den = 1.0 - b**2
    ci = pi + ((b * ew - dw) / den)[:, None] * ni
    cj = pj + ((ew - b * dw) / den)[:, None] * nj
    centre = 0.5 * (ci + cj)
    radius = 0.5 * (np.linalg.norm(pi - centre, axis=1) + np.linalg.norm(pj - centre, axis=1))
    return centre, radius


def _circle_hypotheses(
    p: FloatArray, tree: cKDTree, first: FloatArray, d: FloatArray, reach: float
) -> tuple[FloatArray, FloatArray]:
    """Axis points and radii from Kåsa circle fits of each first point's neighbourhood."""
    k = min(_CIRCLE_NEIGHBOURS, len(p))
    dist, nb = tree.query(first, k=k, distance_upper_bound=reach)
    valid = np.isfinite(dist)
    E = _perpendicular_bases(d)
    loc = np.einsum("hkc,hcj->hkj", p[np.where(valid, nb, 0)], E)  # (H, K, 2)
    A = np.concatenate([2.0 * loc, np.ones((*loc.shape[:2], 1))], axis=2)
    w = valid.astype(float)
    AtA = np.einsum("hki,hk,hkj->hij", A, w, A) + 1e-12 * np.eye(3)
    Atb = np.einsum("hki,hk,hk->hi", A, w, np.sum(loc**2, axis=2))
    sol = np.linalg.solve(AtA, Atb[..., None])[..., 0]
    r2 = sol[:, 2] + sol[:, 0] ** 2 + sol[:, 1] ** 2
    radius = np.where((valid.sum(axis=1) >= 6) & (r2 > 0), np.sqrt(np.abs(r2)), np.nan)
    return np.einsum("hcj,hj->hc", E, sol[:, :2]), radius


def _score(
    p: FloatArray,
    n: FloatArray,
    centre: FloatArray,
    d: FloatArray,
    radius: FloatArray,
    threshold: float | None,
    max_normal_angle_deg: float | None,
) -> FloatArray:
    """Score (H,) of each hypothesis on points ``p`` (K, 3) with normals ``n``; lower is better."""
    v = p[None, :, :] - centre[:, None, :]  # (H, K, 3)
    u = v - np.einsum("hkc,hc->hk", v, d)[:, :, None] * d[:, None, :]
    rho = np.maximum(np.sqrt(np.einsum("hkc,hkc->hk", u, u)), 1e-12)
    e = np.abs(rho - radius[:, None])
    if threshold is None:
        return np.median(e, axis=1)
    if max_normal_angle_deg is not None:
        cos_radial = np.abs(np.einsum("hkc,kc->hk", u, n)) / rho
        e = np.where(cos_radial >= np.cos(np.radians(max_normal_angle_deg)), e, threshold)
    return np.sum(np.minimum(e, threshold) ** 2, axis=1)


def rank_cylinder_hypotheses(
    points: ArrayLike,
    normals: ArrayLike,
    *,
    radius_range: tuple[float, float] | None = None,
    threshold: float | None = None,
    max_normal_angle_deg: float | None = None,
    n_hypotheses: int = 500,
    n_score: int = 2000,
    pairs: ArrayLike | None = None,
    reach_m: float = np.inf,
    seed: int = 0,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """The best few cylinder hypotheses from point+normal pairs, best first (module notes).

    Parameters
    ----------
    points, normals : array-like, shape (N, 3)
        Surface points (m) and their unit normals (sign arbitrary).
    radius_range : (min, max), optional
        Hypotheses with a radius outside are discarded.
    threshold : float, optional
        MSAC inlier distance ``t`` (m); without it the score is the median ``|eᵢ|``.
    max_normal_angle_deg : float, optional
        With ``threshold``: a point whose normal is further than this from the
        radial direction counts as an outlier.
    n_hypotheses : int
        Uniform random pairs drawn when ``pairs`` is not given.
    n_score : int
        Points the hypotheses are scored on.
    pairs : array-like of int, shape (H, 2), optional
        Index pairs to use (e.g. nearby points in a cluttered cloud).
    reach_m : float
        Radius of the neighbourhood of the circle fits.

    Returns
    -------
    points, directions, radii, scores : ndarray, shapes (H, 3), (H, 3), (H,), (H,)
        Up to 40 hypotheses (m, unit, m) sorted by their score (m or m²).

    Raises
    ------
    EstimationError
        No hypothesis within ``radius_range``.
    """
    p = np.asarray(points, dtype=float)
    n = np.asarray(normals, dtype=float)
    rng = np.random.default_rng(seed)
    drawn = rng.integers(0, len(p), size=(n_hypotheses, 2)) if pairs is None else pairs
    ij = np.asarray(drawn, dtype=np.intp).reshape(-1, 2)
    d = np.cross(n[ij[:, 0]], n[ij[:, 1]])
    s = np.linalg.norm(d, axis=1)
    ij, d = ij[s > _MIN_SINE], d[s > _MIN_SINE] / s[s > _MIN_SINE, None]
    pi, pj = p[ij[:, 0]], p[ij[:, 1]]
    c1, r1 = _pair_hypotheses(pi, pj, n[ij[:, 0]], n[ij[:, 1]], d)
    c2, r2 = _circle_hypotheses(p, cKDTree(p), pi, d, reach_m)
    centre, radius, d = np.vstack([c1, c2]), np.concatenate([r1, r2]), np.vstack([d, d])
    keep = np.isfinite(radius)
    if radius_range is not None:
        keep &= (radius >= radius_range[0]) & (radius <= radius_range[1])
    centre, radius, d = centre[keep], radius[keep], d[keep]
    if len(radius) == 0:
        raise EstimationError(
            "no cylinder hypothesis within the radius range from the point normals"
        )
    pick = rng.choice(len(p), size=min(n_score, len(p)), replace=False)
    coarse = _score(
        p[pick[:_COARSE_POINTS]],
        n[pick[:_COARSE_POINTS]],
        centre,
        d,
        radius,
        threshold,
        max_normal_angle_deg,
    )
    top = np.argsort(coarse)[:_FINE_HYPOTHESES]  # only the best few are scored on all points
    centre, d, radius = centre[top], d[top], radius[top]
    score = _score(p[pick], n[pick], centre, d, radius, threshold, max_normal_angle_deg)
    order = np.argsort(score)
    return centre[order], d[order], radius[order], score[order]


def ransac_cylinder(
    points: ArrayLike, normals: ArrayLike, **options: Any
) -> tuple[FloatArray, FloatArray, float, float]:
    """The best hypothesis of :func:`rank_cylinder_hypotheses` (same options).

    Returns
    -------
    point, direction, radius, score
        Axis point (m), unit direction, radius (m) and score (m or m²).
    """
    centre, d, radius, score = rank_cylinder_hypotheses(points, normals, **options)
    return centre[0], d[0], float(radius[0]), float(score[0])
