"""Local pipe fit of one keyframe, what the keyframe sees, and which points are the wall.

The pipe axis and radius come from the shared robust cylinder fit
(:func:`pipeslam.cylinder.fit_cylinder`) in the keyframe's base frame.  With
``e_i`` the signed radial residual (positive outside), ``s_i`` the axial
coordinate along the fitted direction and ``b_i = max(k · c σ_i, b_min)`` the
wall band (``σ_i`` the predicted radial noise, ``c = rmse / median σ_i`` over
the fit's inliers, so the band follows the observed noise level), the points
are labelled

* ``WALL``        ``|e_i| ≤ b_i``: used for registration and fits;
* ``BEYOND_END``  off the wall beyond (or within R/8 before) the far end of
  the wall's axial coverage (an open end, the wall behind it, an end cap);
  in an ``end`` keyframe also the wall-like points past that end;
* ``DEBRIS``      ``e_i < −b_i`` before the end and not on a second cylinder;
  not called in a bend keyframe, whose outer wall lies inside both straights;
* ``OFF_AXIS``    the rest: pipe surface off this keyframe's cylinder (a bend's
  wall, a junction's opening, a joint gap).  Registration uses it, fits do not.

Shape: ``bend`` when the off-wall points hold a second cylinder of similar
radius (0.7–1.4 R, robust fit) whose axis is more than ``bend_angle_deg``
from the first (its inliers are pipe surface, never debris); ``end`` when at least ``end_fraction`` of the
points lie beyond the end of the wall's coverage, or the wall stops there
abruptly well inside the range gate (an open end into nothing); ``junction`` when the wall has an opening: a clock
sector of at least ``sector_outside_deg`` missing from a densely seen ring of
wall that the wall continues past (checked first);
``straight`` otherwise; ``unknown`` when there are too few points to fit.

Covariance: 5×5 over ``[y0, z0, φ, θ, R]`` in ``T_base_axis`` (x along the
axis at ``point_base``): ``y0, z0`` the axis offset across the axis, ``φ, θ``
the direction's azimuth/elevation about that frame's x axis, ``R`` the radius.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from pipeslam.config import LidarFrontendConfig
from pipeslam.cylinder import CylinderFit, cylinder_residuals, fit_cylinder
from pipeslam.cylinder_ransac import estimate_normals, ransac_cylinder
from pipeslam.errors import EstimationError

__all__ = ["LocalPipeFit", "PointLabel", "fit_local_pipe", "predicted_radial_sigma"]

FloatArray = NDArray[np.float64]
Shape = Literal["straight", "bend", "junction", "end", "unknown"]
_REORDER = [0, 1, 3, 4, 2]  # cylinder.py's [Y0, Z0, R, φ, θ] -> [Y0, Z0, φ, θ, R]
_SECOND_SAMPLE = 1000  # off-wall points the second cylinder's RANSAC start looks at
_SECOND_HYPOTHESES = 150  # point pairs it draws
_SECOND_ITERATIONS = 10  # LM iterations per gate round of its refinement


class PointLabel(enum.IntEnum):
    """What a keyframe point is taken to be."""

    WALL = 0
    OFF_AXIS = 1
    DEBRIS = 2
    BEYOND_END = 3


@dataclass(frozen=True, slots=True)
class LocalPipeFit:
    """The pipe seen by one keyframe, in its base frame (see the module docstring).

    ``point_base`` (3,) axis point nearest the wall's centroid, ``direction_base``
    (3,) unit axis, ``radius_m``; ``covariance`` (5, 5) over ``[y0, z0, φ, θ, R]``
    in ``T_base_axis`` (4, 4); ``rmse_m``/``sigma0_m`` of the wall inliers;
    ``bend_angle_deg`` the angle between this axis and a second cylinder through
    the off-wall points (0 without one; a lower bound on a bend's angle, since
    only part of the bend is in view); ``second`` that cylinder's ``(point,
    direction, radius)`` in the base frame, or None (the next keyframe's start).
    """

    point_base: FloatArray
    direction_base: FloatArray
    radius_m: float
    covariance: FloatArray
    T_base_axis: FloatArray
    rmse_m: float
    sigma0_m: float
    n_inliers: int
    shape: Shape
    bend_angle_deg: float
    second: tuple[FloatArray, FloatArray, float] | None = None


def predicted_radial_sigma(
    range_m: FloatArray,
    ray: FloatArray,
    normal: FloatArray,
    range_sigma_m: float,
    divergence_rad: float,
) -> FloatArray:
    """1σ noise of each point along the wall normal, m (N,).

    ``σ² = (σ_r cos i)² + (½ · range · divergence · sin i)²`` with the incidence
    ``cos i = |ray · normal|``: range noise projected on the normal plus the
    beam footprint's spread across an inclined wall.
    """
    cos_i = np.abs(np.einsum("ij,ij->i", ray, normal))
    sin_i = np.sqrt(np.clip(1.0 - cos_i**2, 0.0, None))
    return np.hypot(range_sigma_m * cos_i, 0.5 * range_m * divergence_rad * sin_i)


def radial_normals(points: FloatArray, point: FloatArray, direction: FloatArray) -> FloatArray:
    """Unit normals (N, 3) of a cylinder at the points: the radial direction away from the axis."""
    rel = points - point
    radial = rel - (rel @ direction)[:, None] * direction
    norm = np.linalg.norm(radial, axis=1, keepdims=True)
    return radial / np.where(norm > 0, norm, 1.0)


def _coverage_end(s_wall: FloatArray, bin_m: float, gap_bins: int = 2) -> tuple[float, bool]:
    """Far end of the wall's axial coverage, and whether the wall stops there abruptly.

    Walking forward from the median, the end is the start of the first run of
    ``gap_bins`` empty bins (or the last point).  The stop is abrupt when the
    two bins before it still hold at least 2 % of the fullest bin: a dense wall
    that ends, rather than the far wall thinning out with range.
    """
    edges = np.arange(s_wall.min(), s_wall.max() + bin_m, bin_m)
    counts, _ = np.histogram(s_wall, bins=np.append(edges, edges[-1] + bin_m))
    counts = np.append(counts, np.zeros(gap_bins, dtype=counts.dtype))
    edges = np.append(edges, edges[-1] + bin_m * np.arange(1, gap_bins + 1))
    start = int(np.searchsorted(edges, np.median(s_wall), side="right") - 1)
    empty = np.convolve(counts[start:] == 0, np.ones(gap_bins), mode="valid") >= gap_bins
    stop = start + int(np.flatnonzero(empty)[0])
    before = counts[max(stop - 2, 0) : stop]
    abrupt = before.size > 0 and float(before.mean()) >= 0.02 * float(counts.max())
    return float(edges[stop]), bool(abrupt)


def _longest_run(occupied: NDArray[np.bool_]) -> int:
    """Longest circular run of True in a 1-D boolean array."""
    if occupied.all():
        return len(occupied)
    rolled = np.roll(occupied, -int(np.argmin(occupied))).astype(int)  # start on a False
    edges = np.flatnonzero(np.diff(np.concatenate([[0], rolled, [0]])))
    return int((edges[1::2] - edges[::2]).max()) if edges.size else 0


def _opening_deg(s: FloatArray, clock: FloatArray, row_m: float, bin_deg: float = 10.0) -> float:
    """Widest clock sector missing from a dense ring of wall points that the wall continues past.

    Wall points are binned by axial rows of ``row_m`` and clock bins; in rows with
    at least 5 points per bin on average a bin is missing below a fifth of the
    row's mean.  A hole counts only between two complete dense rows (so the
    slanted edge of the field of view, or a bend where the wall ends on one
    side, is not an opening).
    """
    n_bins = round(360.0 / bin_deg)
    rows = np.floor((s - s.min()) / row_m).astype(int)
    cols = (np.degrees(clock) % 360.0 / bin_deg).astype(int) % n_bins
    n_rows = int(rows.max()) + 1
    grid = np.bincount(rows * n_bins + cols, minlength=n_rows * n_bins).reshape(n_rows, n_bins)
    mean = grid.mean(axis=1)
    dense = mean >= 5.0
    hole = np.array([_longest_run(r < 0.2 * m) for r, m in zip(grid, mean, strict=True)]) * bin_deg
    complete = np.flatnonzero(dense & (hole == 0))
    if complete.size < 2:
        return 0.0
    between = (
        dense
        & (hole > 0)
        & (np.arange(len(hole)) > complete[0])
        & (np.arange(len(hole)) < complete[-1])
    )
    return float(hole[between].max()) if between.any() else 0.0


def _second_fit(
    points: FloatArray,
    radius_m: float,
    min_points: int,
    band_m: float,
    init: tuple[FloatArray, FloatArray, float] | None = None,
) -> CylinderFit | None:
    """A cylinder of similar radius through the off-wall points (a bend's next straight), or None.

    Started from ``init`` (the previous keyframe's second cylinder) when it still
    holds enough inliers; otherwise from a RANSAC of ``_SECOND_HYPOTHESES`` point
    pairs among at most ``_SECOND_SAMPLE`` of the points (a bend's next straight
    holds most of them; the full default search costs ~4x as much for the same
    answer), refined on all of them.  A start with fewer than ``min_points // 4``
    points within ``band_m`` of its surface is not refined (off-wall points
    that are no cylinder cost the refinement its most iterations).
    """
    need = max(min_points // 4, 10)
    if len(points) < need:
        return None
    radius_range = (0.7 * radius_m, 1.4 * radius_m)
    for start in ([init] if init is not None else []) + [None]:
        try:
            if start is None:
                sample = points[_fit_subset(len(points), _SECOND_SAMPLE)]
                normals, _ = estimate_normals(sample)
                point, d, r, _ = ransac_cylinder(
                    sample, normals, radius_range=radius_range, n_hypotheses=_SECOND_HYPOTHESES
                )
                start = (point, d, r)
            near = np.abs(cylinder_residuals(points, *start)) <= band_m
            if np.count_nonzero(near) < need:
                continue
            fit = fit_cylinder(
                points, init=start, radius_range=radius_range, max_iterations=_SECOND_ITERATIONS
            )
        except EstimationError:
            continue
        if fit.inliers.sum() >= need:
            return fit
    return None


def _fit_subset(n: int, max_points: int) -> NDArray[np.int64]:
    """Indices of at most ``max_points`` of ``n`` points, a fixed random draw (all when fewer)."""
    if n <= max_points:
        return np.arange(n)
    return np.sort(np.random.default_rng(n).choice(n, max_points, replace=False))


def fit_local_pipe(
    points_base: FloatArray,
    point_sigma_m: FloatArray | None,
    config: LidarFrontendConfig,
    *,
    init: LocalPipeFit | None = None,
    radius_range: tuple[float, float] | None = None,
    sensor_base: FloatArray | None = None,
    max_range_m: float | None = None,
) -> tuple[LocalPipeFit | None, NDArray[np.uint8]]:
    """Fit the keyframe's pipe and label its points (:class:`PointLabel`), shape (N,).

    ``sensor_base`` (3,) the LiDAR origin and ``max_range_m`` its range gate let
    a wall that stops abruptly short of the range limit count as an open end.

    The cylinder is fitted to a random ``config.fit_max_points`` of the points
    (its covariance is that of those points; the labels cover all).

    Returns ``(None, all WALL)`` when fewer than ``config.fit_min_points`` points
    are given or the fit fails: nothing is rejected without a pipe to judge by.
    """
    n = len(points_base)
    labels = np.full(n, PointLabel.WALL, dtype=np.uint8)
    if n < config.fit_min_points:
        return None, labels
    start = None if init is None else (init.point_base, init.direction_base, init.radius_m)
    try:
        subset = _fit_subset(n, config.fit_max_points)
        fit = fit_cylinder(
            points_base[subset],
            sigmas=None if point_sigma_m is None else point_sigma_m[subset],
            init=start,
            radius_range=radius_range,
        )
    except EstimationError:
        return None, labels
    d, R = fit.direction, fit.radius_m
    e = cylinder_residuals(points_base, fit.point, d, R)
    s = (points_base - fit.point) @ d
    if point_sigma_m is None:
        sig = np.full(n, fit.rmse_m)
    else:  # the predicted noise pattern, scaled to the residual level the fit found
        sig = point_sigma_m * (fit.rmse_m / float(np.median(point_sigma_m[subset][fit.inliers])))
    band = np.maximum(config.wall_band_sigma * sig, config.wall_band_min_m)
    wall = np.abs(e) <= band
    if wall.sum() < config.fit_min_points:
        return None, labels

    s_end, abrupt = _coverage_end(s[wall], bin_m=0.25 * R)
    if abrupt and sensor_base is not None and max_range_m is not None:
        s_sensor = float((np.asarray(sensor_base, dtype=float) - fit.point) @ d)
        abrupt = float(np.hypot(s_end - s_sensor, R)) < 0.9 * max_range_m  # not the range limit
    else:
        abrupt = False
    beyond = ~wall & (s > s_end - 0.125 * R)
    is_end = abrupt or bool(beyond.mean() >= config.end_fraction)
    if is_end:  # the wall seen past the end (the rim of a wall behind it) is not this pipe
        beyond |= s > s_end
    inside = ~wall & (e < -band) & ~beyond
    bend_angle = 0.0
    rest = ~wall
    second = _second_fit(
        points_base[rest],
        R,
        config.fit_min_points,
        max(config.wall_band_sigma * fit.rmse_m, config.wall_band_min_m),
        None if init is None else init.second,
    )
    if second is not None:
        bend_angle = float(np.degrees(np.arccos(min(abs(float(second.direction @ d)), 1.0))))
        on_second = np.zeros(n, dtype=bool)
        on_second[np.flatnonzero(rest)[second.inliers]] = True
        inside &= ~on_second
        if bend_angle > config.bend_angle_deg:
            beyond &= ~on_second
    rel = points_base[wall] - fit.point
    clock = np.arctan2(rel @ fit.T_world_fit[:3, 2], rel @ fit.T_world_fit[:3, 1])

    if _opening_deg(s[wall], clock, row_m=0.5 * R) >= config.sector_outside_deg:
        shape: Shape = "junction"
    elif bend_angle > config.bend_angle_deg:
        shape = "bend"
    elif is_end:
        shape = "end"
    else:
        shape = "straight"

    if shape == "bend":  # a bend's outer wall lies inside both straight cylinders: no debris call
        inside[:] = False
    labels[~wall] = PointLabel.OFF_AXIS
    labels[inside] = PointLabel.DEBRIS
    labels[beyond] = PointLabel.BEYOND_END
    result = LocalPipeFit(
        point_base=fit.point,
        direction_base=d,
        radius_m=R,
        covariance=fit.covariance[np.ix_(_REORDER, _REORDER)],
        T_base_axis=fit.T_world_fit,
        rmse_m=fit.rmse_m,
        sigma0_m=fit.sigma0_m,
        n_inliers=int(wall.sum()),
        shape=shape,
        bend_angle_deg=bend_angle,
        second=None if second is None else (second.point, second.direction, second.radius_m),
    )
    return result, labels
