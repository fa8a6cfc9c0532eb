"""Per-scan LiDAR preprocessing, each step as the LiDAR reconstruction paper did it.

1. Livox tags: keep points whose spatial-confidence bits (tag & 0b11) are in
   ``lidar.keep_tags`` (0 = normal; 1..3 = high/moderate/low-confidence noise).
2. Range gate: keep ``lidar.min_range_m <= |p| <= lidar.max_range_m``.
3. Statistical outlier removal: for each point the mean distance ``d̄_i`` to
   its ``k`` nearest neighbours; drop points with
   ``d̄_i > mean(d̄) + std_ratio · std(d̄)`` (3σ by default).  A vectorised
   ``cKDTree`` query gives the same statistic as open3d's
   ``remove_statistical_outlier`` (open3d counts the point itself among its
   neighbours; here the point is excluded).
4. Voxel downsampling (:func:`voxel_downsample`) is applied to the keyframe
   after deskew and aggregation, where it no longer mixes per-point times.
   The LiDAR front end runs step 3 there too, on the voxel centroids (five
   times fewer points than the raw frames it gathers, and a mid-air outlier
   stays isolated there), with :func:`voxel_reduce` (centroids and one
   random member per voxel from one sort) and
   :func:`isolated_outlier_mask` (the statistic only where an outlier
   can be).

Points stay in the LiDAR frame; per-point times and attributes follow them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from pipeslam.config import PipeslamConfig
from pipeslam.errors import InputError
from pipeslam.types import LidarScan

__all__ = [
    "CleanScan",
    "VoxelGrid",
    "isolated_outlier_mask",
    "preprocess_scan",
    "range_mask",
    "statistical_outlier_mask",
    "tag_mask",
    "voxel_downsample",
    "voxel_reduce",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class CleanScan:
    """A scan after preprocessing: ``points_lidar`` (N, 3), ``t_ns`` (N,) absolute point times.

    ``dropped`` counts the points each step removed (``tag``, ``range``, ``outlier``).
    """

    t_ns: int
    points_lidar: FloatArray
    point_t_ns: NDArray[np.int64]
    dropped: dict[str, int]


def tag_mask(tag: NDArray | None, keep_tags: tuple[int, ...], n: int) -> NDArray[np.bool_]:
    """True where the Livox spatial-confidence bits (``tag & 3``) are in ``keep_tags`` (all True without tags)."""
    if tag is None:
        return np.ones(n, dtype=bool)
    keep = np.zeros(4, dtype=bool)
    keep[[t for t in keep_tags if 0 <= t <= 3]] = True
    return keep[np.asarray(tag, dtype=np.uint8) & 0b11]


def range_mask(
    points_lidar: FloatArray, min_range_m: float, max_range_m: float
) -> NDArray[np.bool_]:
    """True where ``min_range_m <= |p| <= max_range_m`` for points (N, 3) in the sensor frame."""
    r2 = np.einsum("ij,ij->i", points_lidar, points_lidar)
    return (r2 >= min_range_m**2) & (r2 <= max_range_m**2)


def statistical_outlier_mask(
    points: FloatArray, neighbors: int, std_ratio: float
) -> NDArray[np.bool_]:
    """True for inliers: mean k-NN distance within ``mean + std_ratio · std`` of all points'."""
    n = len(points)
    if n <= neighbors:
        return np.ones(n, dtype=bool)
    dist, _ = cKDTree(points).query(points, k=neighbors + 1)
    mean_d = dist[:, 1:].mean(axis=1)
    return mean_d <= mean_d.mean() + std_ratio * mean_d.std()


def isolated_outlier_mask(
    points: FloatArray,
    counts: NDArray[np.int64],
    neighbors: int,
    std_ratio: float,
    *,
    cell_m: float,
    sample: int = 1000,
    seed: int = 0,
) -> NDArray[np.bool_]:
    """Statistical outlier removal (step 3) of voxel centroids, judged only where an outlier can be.

    ``points`` (M, 3) voxel centroids, ``counts`` (M,) raw points in each.
    The statistic is that of :func:`statistical_outlier_mask` (mean distance
    ``d̄_i`` to the ``neighbors`` nearest other centroids; drop
    ``d̄_i > mean(d̄) + std_ratio · std(d̄)``), with two shortcuts: the mean
    and standard deviation are taken over a seeded random ``sample`` of the
    centroids, and ``d̄_i`` is computed only for isolated voxels: those that
    hold a single raw return and share their cube of edge ``cell_m`` with no
    other voxel.  A multipath or dust return lies at a random range, alone;
    a voxel of two or more returns, or with a neighbour within
    ``√3 · cell_m``, is surface, and is kept (what the full statistic removes
    among those is sparse real surface at the edge of the view: on the lab
    mission a third of its removals).  Returns (M,) True for inliers.
    """
    n = len(points)
    if n <= neighbors:
        return np.ones(n, dtype=bool)
    keys = np.floor(points / cell_m).astype(np.int64)
    keys -= keys.min(axis=0)
    extent = keys.max(axis=0) + 1
    if float(np.prod(extent.astype(float))) < 2.0**62:
        linear = (keys[:, 0] * extent[1] + keys[:, 1]) * extent[2] + keys[:, 2]
        _, cell, per_cell = np.unique(linear, return_inverse=True, return_counts=True)
    else:
        _, cell, per_cell = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    candidates = np.flatnonzero((counts == 1) & (per_cell[cell.ravel()] == 1))
    keep = np.ones(n, dtype=bool)
    if len(candidates) == 0:
        return keep
    tree = cKDTree(points, balanced_tree=False)
    rows = np.random.default_rng(seed).choice(n, min(sample, n), replace=False)
    d_sample = tree.query(points[rows], k=neighbors + 1)[0][:, 1:].mean(axis=1)
    threshold = d_sample.mean() + std_ratio * d_sample.std()
    d_candidates = tree.query(points[candidates], k=neighbors + 1)[0][:, 1:].mean(axis=1)
    keep[candidates] = d_candidates <= threshold
    return keep


@dataclass(frozen=True, slots=True)
class VoxelGrid:
    """Points reduced to voxels (:func:`voxel_reduce`), voxels in ascending key order.

    ``centroids`` (M, 3); ``counts`` (M,) points per voxel; ``pick`` (M,) the
    index of one member per voxel drawn at random (seeded); ``inverse`` (N,)
    each point's voxel.
    """

    centroids: FloatArray
    counts: NDArray[np.int64]
    pick: NDArray[np.int64]
    inverse: NDArray[np.int64]


def voxel_reduce(points: NDArray, voxel_m: float, seed: int) -> VoxelGrid:
    """Voxel centroids and one random member per voxel, from one sort of the points (N, 3).

    The random member is the one first in a seeded random permutation of the
    points (a uniform draw that does not depend on the point's position or
    noise); voxels are ordered as :func:`voxel_downsample_indexed` orders
    them.  ``voxel_m`` ≤ 0 keeps every point as its own voxel.
    """
    points = np.asarray(points, dtype=float)
    n = len(points)
    if points.ndim != 2 or points.shape[1] != 3 or n == 0:
        raise InputError(f"voxel_reduce: expected (N > 0, 3) points, got {points.shape}")
    if voxel_m <= 0:
        every = np.arange(n)
        return VoxelGrid(
            centroids=points, counts=np.ones(n, dtype=np.int64), pick=every, inverse=every
        )
    keys = np.floor(points / voxel_m).astype(np.int64)
    columns = [keys[:, k] - keys[:, k].min() for k in range(3)]  # column-wise: faster than axis=0
    extent = [int(c.max()) + 1 for c in columns]
    rank = np.empty(n, dtype=np.int64)
    rank[np.random.default_rng(seed).permutation(n)] = np.arange(n)
    if float(np.prod(np.array(extent, dtype=float))) * n < 2.0**62:  # voxel, rank in one int64
        linear = (columns[0] * extent[1] + columns[1]) * extent[2] + columns[2]
        order = np.argsort(linear * n + rank)  # by voxel, then by the random rank
        sorted_keys = linear[order]
        change = sorted_keys[1:] != sorted_keys[:-1]
    else:
        order = np.lexsort((rank, columns[2], columns[1], columns[0]))
        sorted_cols = keys[order]
        change = np.any(sorted_cols[1:] != sorted_cols[:-1], axis=1)
    starts = np.flatnonzero(np.concatenate([[True], change]))
    counts = np.diff(np.append(starts, n))
    inverse = np.empty(n, dtype=np.int64)
    inverse[order] = np.repeat(np.arange(len(starts)), counts)
    sums = np.column_stack([np.bincount(inverse, points[:, k], len(starts)) for k in range(3)])
    return VoxelGrid(
        centroids=sums / counts[:, None], counts=counts, pick=order[starts], inverse=inverse
    )


def voxel_downsample(points: NDArray, voxel_m: float) -> FloatArray:
    """One point per occupied voxel of edge ``voxel_m``: the centroid of its points, shape (M, 3)."""
    return voxel_downsample_indexed(points, voxel_m)[0]


def voxel_downsample_indexed(
    points: NDArray, voxel_m: float
) -> tuple[FloatArray, NDArray[np.int64]]:
    """Voxel centroids (M, 3) and, for each input point, the index of its voxel (N,)."""
    points = np.asarray(points, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3:
        raise InputError(f"points: expected shape (N, 3), got {points.shape}")
    if voxel_m <= 0 or len(points) == 0:
        return points, np.arange(len(points))
    keys = np.floor(points / voxel_m).astype(np.int64)
    keys -= keys.min(axis=0)
    extent = keys.max(axis=0) + 1
    if float(np.prod(extent.astype(float))) < 2.0**62:  # one int64 per voxel: a 1-D unique is fast
        linear = (keys[:, 0] * extent[1] + keys[:, 1]) * extent[2] + keys[:, 2]
        _, inverse, counts = np.unique(linear, return_inverse=True, return_counts=True)
    else:
        _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    sums = np.column_stack([np.bincount(inverse, points[:, k], len(counts)) for k in range(3)])
    return sums / counts[:, None], inverse


def preprocess_scan(
    scan: LidarScan, config: PipeslamConfig, *, outliers: bool = True, max_points: int = 0
) -> CleanScan:
    """Apply tag filter, range gate and statistical outlier removal to one scan (LiDAR frame).

    ``outliers=False`` skips the outlier removal (the LiDAR front end runs it
    once per keyframe, on the voxelised cloud).  ``max_points`` > 0: when more
    than that many points pass the tag filter and range gate, each is kept
    with probability ``max_points / n`` (a draw seeded by the scan time;
    ``dropped["decimate"]`` counts the rest): a MID-70 frame holds 8-9k, its
    keyframes fill 1 cm voxels several times over, and every later step costs
    per point.  A sparser sensor is left as it is.
    """
    points = np.asarray(scan.points, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3:
        raise InputError(
            f"LidarScan at t_ns={scan.t_ns}: points must have shape (N, 3), got {points.shape}"
        )
    offsets = np.asarray(scan.point_offset_ns, dtype=np.int64)
    if offsets.shape != (len(points),):
        raise InputError(
            f"LidarScan at t_ns={scan.t_ns}: point_offset_ns has shape {offsets.shape}, expected ({len(points)},)"
        )
    lc, fc = config.lidar, config.frontend.lidar
    keep = tag_mask(scan.tag, lc.keep_tags, len(points))
    dropped = {"tag": int((~keep).sum())}
    in_range = range_mask(points, lc.min_range_m, lc.max_range_m)
    dropped["range"] = int((keep & ~in_range).sum())
    keep &= in_range
    if max_points < 0:
        raise InputError(f"max_points must be >= 0, got {max_points}")
    n_valid = int(keep.sum())
    if 0 < max_points < n_valid:
        drawn = np.random.default_rng(scan.t_ns).random(len(points)) < max_points / n_valid
        dropped["decimate"] = int((keep & ~drawn).sum())
        keep &= drawn
    idx = np.flatnonzero(keep)
    if fc.sor_enabled and outliers:
        inl = statistical_outlier_mask(points[idx], fc.sor_neighbors, fc.sor_std_ratio)
        dropped["outlier"] = int((~inl).sum())
        idx = idx[inl]
    else:
        dropped["outlier"] = 0
    return CleanScan(
        t_ns=scan.t_ns,
        points_lidar=points[idx],
        point_t_ns=scan.t_ns + offsets[idx],
        dropped=dropped,
    )
