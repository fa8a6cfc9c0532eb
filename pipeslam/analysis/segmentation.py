"""Finding one cylinder in a cluttered cloud: remove large planes, search candidates, refine.

Recipe (:func:`find_cylinder`); every scale comes from the radius range
``[r_min, r_max]`` and the cloud's own spacing and roughness, nothing from a
particular scene:

1. A working copy voxel-downsampled at ``v = r_max / 20``; its median point
   spacing ``h`` and roughness ``ρ`` (scatter off local planes, k = 16) give
   the inlier threshold ``t = max(v, 2ρ)`` and the cluster radius
   ``ε = 3 max(v, h)``.
2. Dominant planes removed (:func:`remove_planes`): open3d RANSAC planes with
   threshold ``t``, while the plane is *much larger than any cylinder of the
   range* (its median local narrow width exceeds ``2.5 r_max``).
3. Up to 40 ranked cylinder hypotheses from pairs of points ``≤ r_max`` apart
   with their normals (:func:`pipeslam.cylinder_ransac.rank_cylinder_hypotheses`,
   MSAC with ``t``, normals within 30° of radial).
4. For the 3 best distinct hypotheses: the largest DBSCAN cluster (``ε``) of its
   inliers, the full-resolution points within ``ε`` of it refined by the robust
   weighted LM (:func:`pipeslam.cylinder.fit_cylinder`), the cluster regrown
   from the refined cylinder and refitted until it settles.
5. The refined candidate of least MSAC cost on the union of their points wins.

Without a radius range there is no scale to tell a table from a pipe wall: the
cloud is taken to be mostly one cylinder and fitted directly.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from pipeslam.cylinder import CylinderFit, cylinder_residuals, fit_cylinder, fit_cylinder_paper
from pipeslam.cylinder_ransac import estimate_normals, rank_cylinder_hypotheses
from pipeslam.errors import EstimationError, InputError

__all__ = ["CylinderSearch", "find_cylinder", "remove_planes"]

_log = logging.getLogger(__name__)

_VOXELS_PER_RMAX = 20.0
_PLANE_OVER_STRIP = 1.5
_MIN_PLANE_FRACTION = 0.05
_ROUGHNESS_TO_THRESHOLD = 2.0
_MAX_PLANES = 10
_N_HYPOTHESES = 3000
_MAX_NORMAL_ANGLE_DEG = 30.0
_GROW_ROUNDS = 5
_N_CANDIDATES = 3
_GATE_SIGMAS = 3.0


@dataclass(frozen=True)
class CylinderSearch:
    """Result of :func:`find_cylinder`.

    Attributes
    ----------
    fit : CylinderFit
        The refined cylinder; ``fit.inliers`` indexes ``indices``.
    indices : ndarray of int, shape (M,)
        The points of the input cloud handed to the refinement (the candidate's cluster).
    planes : ndarray, shape (P, 4)
        Removed planes ``[a, b, c, d]`` with ``a x + b y + c z + d = 0``.
    method : str
        ``"robust-lm"`` or ``"paper-lm"``.
    """

    fit: CylinderFit
    indices: NDArray[np.intp]
    planes: NDArray[np.float64]
    method: str


def local_width(uv: NDArray[np.float64], half_side: float) -> float:
    """Median over points of the local narrow width of a 2-D point set, m.

    Around each point the points within a square of about half-side
    ``half_side`` (m; the 9 × 9 grid cells of side ``half_side / 4.5`` centred on
    the point's cell) are taken; their narrow width is ``2√3·σ_min`` (the side of
    a filled square, the width of a strip).  The moments are box-summed with
    integral images (vectorised).
    """
    cell = half_side / 4.5
    xy = uv - uv.min(axis=0)
    ij = np.floor(xy / cell).astype(np.int64)
    shape = tuple(ij.max(axis=0) + 1)
    moments = np.zeros((6, shape[0] + 9, shape[1] + 9))
    values = [
        np.ones(len(uv)),
        xy[:, 0],
        xy[:, 1],
        xy[:, 0] ** 2,
        xy[:, 0] * xy[:, 1],
        xy[:, 1] ** 2,
    ]
    for m, v in zip(moments, values, strict=True):  # 6 moments, each vectorised over points
        np.add.at(m, (ij[:, 0] + 5, ij[:, 1] + 5), v)
    integral = np.cumsum(np.cumsum(moments, axis=1), axis=2)
    i, j = ij[:, 0] + 5, ij[:, 1] + 5
    box = integral[:, i + 4, j + 4] - integral[:, i - 5, j + 4] - integral[:, i + 4, j - 5]
    box = box + integral[:, i - 5, j - 5]
    n, sx, sy, sxx, sxy, syy = box
    mx, my = sx / n, sy / n
    cxx, cxy, cyy = sxx / n - mx**2, sxy / n - mx * my, syy / n - my**2
    smallest = 0.5 * (cxx + cyy) - np.sqrt(0.25 * (cxx - cyy) ** 2 + cxy**2)
    return float(np.median(2.0 * np.sqrt(3.0 * np.maximum(smallest, 0.0))))


def remove_planes(
    points: NDArray[np.float64], threshold: float, r_max: float, seed: int = 0
) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """Mask of points off the dominant large planes, and those planes (P, 4).

    A RANSAC plane (open3d ``segment_plane``, distance ``t = threshold``, m) is
    removed when it is much wider than any cylinder of radius ``≤ r_max`` can make
    it: a plane tangent to such a cylinder holds a strip of width at most
    ``w = 2 min(r_max, √(2 r_max t))``, and the plane must measure ``1.5 w`` or
    more as the median local narrow width of its inliers within about ``±2 r_max``
    (:func:`local_width`; a filled plane measures ``4 r_max``, a pole seen
    with its lamp head, coplanar but no plane, its own thickness).  A plane must
    also hold ≥ 5 % of the points.  The search stops at the first plane that does
    not qualify.  (A heuristic: a plane through a cylinder's axis holds two lines
    ``2r`` apart, but it never wins the RANSAC vote against a real plane.)
    """
    strip = 2.0 * min(r_max, float(np.sqrt(2.0 * r_max * threshold)))
    keep = np.ones(len(points), dtype=bool)
    planes: list[NDArray[np.float64]] = []
    import open3d as o3d  # not at the top: `pipeslam run` imports this module, never calls it

    o3d.utility.random.seed(seed)
    for _ in range(_MAX_PLANES):
        remaining = np.flatnonzero(keep)
        if len(remaining) < max(100, _MIN_PLANE_FRACTION * len(points)):
            break
        cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points[remaining]))
        model, inliers = cloud.segment_plane(threshold, 3, 1000)
        index = remaining[np.asarray(inliers, dtype=np.intp)]
        if len(index) < _MIN_PLANE_FRACTION * len(points):
            break
        _, vectors = np.linalg.eigh(np.cov(points[index].T))
        width = local_width(points[index] @ vectors[:, 1:], 2.0 * r_max)
        _log.debug("plane %s: %d points, local width %.3g m", np.round(model, 4), len(index), width)
        if width < _PLANE_OVER_STRIP * strip:
            break
        keep[index] = False
        planes.append(np.asarray(model, dtype=np.float64))
    return keep, np.asarray(planes, dtype=np.float64).reshape(-1, 4)


def _voxel_indices(points: NDArray[np.float64], voxel: float) -> NDArray[np.intp]:
    """One representative point index per occupied voxel."""
    keys = np.floor((points - points.min(axis=0)) / voxel).astype(np.int64)
    _, first = np.unique(keys, axis=0, return_index=True)
    return np.sort(first)


def _local_pairs(
    points: NDArray[np.float64], n: int, radius: float, rng: np.random.Generator
) -> NDArray[np.intp]:
    """``n`` index pairs of points at most ``radius`` apart (vectorised neighbour draw)."""
    first = rng.integers(0, len(points), size=n)
    k = min(100, len(points))
    dist, nb = cKDTree(points).query(points[first], k=k, distance_upper_bound=radius)
    valid = np.isfinite(dist)
    valid[:, 0] = False  # the point itself
    count = valid.sum(axis=1)
    ok = count > 0
    pick = (rng.random(n) * np.maximum(count, 1)).astype(np.intp)
    column = np.argmax(np.cumsum(valid, axis=1) > pick[:, None], axis=1)
    return np.column_stack([first, nb[np.arange(n), column]])[ok]


def find_cylinder(
    points: NDArray[np.float64],
    *,
    radius_range: tuple[float, float] | None = None,
    paper: bool = False,
    seed: int = 0,
) -> CylinderSearch:
    """Find and fit the best-supported cylinder in a cloud (points (N, 3), m).

    With ``radius_range`` the cloud may hold planes and clutter (see the module
    notes); without it the cloud is fitted directly by the robust fit.
    ``paper=True`` refines the selected points (all of them without a range) with
    the paper's unweighted LM (:func:`pipeslam.cylinder.fit_cylinder_paper`),
    started from the robust fit.

    Raises
    ------
    InputError
        A radius range that is not ``0 ≤ min < max``.
    EstimationError
        No cylinder candidate is found.
    """
    method = "paper-lm" if paper else "robust-lm"
    if radius_range is None:
        fit = fit_cylinder(points, seed=seed)
        if paper:  # the robust fit only picks the basin and the fixed axis
            fit = fit_cylinder_paper(points, init=fit)
        return CylinderSearch(fit, np.arange(len(points)), np.empty((0, 4)), method)
    r_min, r_max = float(radius_range[0]), float(radius_range[1])
    if not 0.0 <= r_min < r_max:
        raise InputError(f"radius range must satisfy 0 <= min < max, got [{r_min}, {r_max}]")
    voxel = r_max / _VOXELS_PER_RMAX
    rng = np.random.default_rng(seed)
    work = _voxel_indices(points, voxel)
    spacing = float(np.median(cKDTree(points[work]).query(points[work], k=2)[0][:, 1]))
    _, roughness = estimate_normals(points[work], k=16)
    threshold = max(voxel, _ROUGHNESS_TO_THRESHOLD * float(np.median(roughness)))
    eps = 3.0 * max(voxel, spacing)
    keep, planes = remove_planes(points[work], threshold, r_max, seed)
    work = work[keep]
    if len(work) < 10:
        raise EstimationError("fewer than 10 points remain after removing the planes")
    wp = points[work]
    normals, _ = estimate_normals(wp, k=16)
    centres, directions, radii, _ = rank_cylinder_hypotheses(
        wp,
        normals,
        radius_range=(r_min, r_max),
        threshold=threshold,
        max_normal_angle_deg=_MAX_NORMAL_ANGLE_DEG,
        n_score=min(len(wp), 5000),
        pairs=_local_pairs(wp, _N_HYPOTHESES, r_max, rng),
        reach_m=r_max,
        seed=seed,
    )
    results = []
    for h in _distinct(directions, radii, threshold)[:_N_CANDIDATES]:
        e = cylinder_residuals(wp, centres[h], directions[h], radii[h])
        members = _largest_cluster(wp, np.abs(e) < threshold, eps)
        if len(members) < 10:
            continue
        try:
            results.append(
                _grow_and_fit(
                    points,
                    wp,
                    members,
                    (centres[h], directions[h], radii[h]),
                    eps,
                    threshold,
                    (r_min, r_max),
                    seed,
                )
            )
        except EstimationError as err:
            _log.debug("candidate %d dropped: %s", h, err)
    if not results:
        raise EstimationError(f"no cylinder of radius within [{r_min}, {r_max}] m found")
    fit, indices = _best(points, results)
    if paper:
        fit = fit_cylinder_paper(points[indices], init=fit)
    return CylinderSearch(fit, indices, planes, method)


def _distinct(directions: NDArray[np.float64], radii: NDArray[np.float64], tol: float) -> list[int]:
    """Indices of ranked hypotheses that differ from every better one (radius or 5° of axis)."""
    chosen: list[int] = []
    for h in range(len(radii)):  # at most 40 hypotheses
        same = [
            abs(radii[h] - radii[c]) < tol
            and abs(directions[h] @ directions[c]) > np.cos(np.radians(5.0))
            for c in chosen
        ]
        if not any(same):
            chosen.append(h)
    return chosen


def _grow_and_fit(
    points: NDArray[np.float64],
    wp: NDArray[np.float64],
    members: NDArray[np.intp],
    init: CylinderFit | tuple[NDArray[np.float64], NDArray[np.float64], float],
    eps: float,
    threshold: float,
    radius_range: tuple[float, float],
    seed: int,
) -> tuple[CylinderFit, NDArray[np.intp]]:
    """Refit while the candidate's cluster (indices into ``wp``) grows along the object."""
    for _ in range(_GROW_ROUNDS):
        near, _ = cKDTree(wp[members]).query(points, k=1, distance_upper_bound=eps)
        indices = np.flatnonzero(np.isfinite(near))
        fit = fit_cylinder(points[indices], init=init, radius_range=radius_range, seed=seed)
        e = cylinder_residuals(wp, fit.point, fit.direction, fit.radius_m)
        grown = _largest_cluster(wp, np.abs(e) < threshold, eps)
        if np.array_equal(grown, members) or len(grown) < 10:
            break
        members, init = grown, fit
    return fit, indices


def _best(
    points: NDArray[np.float64], results: list[tuple[CylinderFit, NDArray[np.intp]]]
) -> tuple[CylinderFit, NDArray[np.intp]]:
    """The refined candidate of least MSAC cost ``Σ min(e², t²)`` on the union of their points.

    ``t`` is three times the largest σ0 of the candidates, so that all are judged alike.
    """
    union = points[np.unique(np.concatenate([idx for _, idx in results]))]
    t = _GATE_SIGMAS * max(fit.sigma0_m for fit, _ in results)
    costs = [
        np.sum(np.minimum(cylinder_residuals(union, f.point, f.direction, f.radius_m) ** 2, t**2))
        for f, _ in results
    ]
    return results[int(np.argmin(costs))]


def _largest_cluster(
    points: NDArray[np.float64], mask: NDArray[np.bool_], eps: float
) -> NDArray[np.intp]:
    """Indices of the largest DBSCAN cluster (``eps``, m) among ``points[mask]``."""
    members = np.flatnonzero(mask)
    if len(members) < 3:
        return members
    import open3d as o3d  # see remove_planes

    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points[members]))
    labels = np.asarray(cloud.cluster_dbscan(eps=eps, min_points=3))
    if not np.any(labels >= 0):
        return members
    return members[labels == np.argmax(np.bincount(labels[labels >= 0]))]
