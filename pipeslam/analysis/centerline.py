"""The pipe's centreline from the map, and each map point's wall coordinates.

The centreline is a polyline of stations every ``station_step_m`` with, per
station, its chainage ``s`` (m), axis point ``c`` (map frame), unit tangent
``t`` (direction of travel) and unit ``up`` (map z made ⟂ t; "right" is
``t × up``).  It is found by iterating, starting from the trajectory (which
runs parallel to the axis):

1. give every map point its nearest station, chainage ``s = s_k + (p − c_k)·t_k``,
   radial vector ``d = (p − c_k) − ((p − c_k)·t_k) t_k``;
2. in slices of ``slice_m`` along ``s`` (by default half the median distance
   of the points from the starting line, within 2 … 10 cm), move the axis to the slice's wall
   centroid (first round) or by the robust Fourier first harmonic ``(a₁, b₁)``
   of ρ(θ) (later rounds, :mod:`pipeslam.analysis.harmonics`); a slice seen
   on only part of its clock (the hidden inner wall of an elbow seen by a
   ring sensor: the harmonics are not fixed there) is centred by a circle of
   the neighbouring full slices' radius fitted to the arc it shows
   (:func:`_partial_centres`), so the axis follows the elbow instead of
   cutting its corner with a chord;
3. take the running median of these shifts over ``smooth_slices`` slices
   (a junction's branch or a defect in one slice does not move the axis),
   smooth the slice centres (Savitzky–Golay, quadratic, so bends keep their
   curvature) and resample them by arc length.  Slices with fewer than half
   the median count of points (the ends of the data) are left out.

Chainage 0 is the axis point nearest the first pose.  The clock angle of a
point is ``θ = atan2(d·right, d·up)``: 0 at the top, 90° on the right looking
along travel.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import median_filter
from scipy.signal import savgol_filter
from scipy.spatial import cKDTree

from pipeslam.analysis.harmonics import fit_harmonics, group_median, group_order
from pipeslam.errors import EstimationError, InputError

__all__ = ["Centerline", "WallCoordinates", "build_centerline", "project_points"]

FloatArray = NDArray[np.floating[Any]]
IntArray = NDArray[np.int64]


@dataclass(frozen=True, slots=True)
class Centerline:
    """Stations along the pipe axis (map frame); all arrays have M rows."""

    chainage_m: FloatArray
    points_map: FloatArray
    tangent: FloatArray
    up: FloatArray
    radius_m: FloatArray

    @property
    def right(self) -> FloatArray:
        """(M, 3) unit vectors ``t × up`` (3 o'clock looking along travel)."""
        return np.cross(self.tangent, self.up)

    def point_at(self, chainage_m: FloatArray) -> FloatArray:
        """Axis points (K, 3) at chainages (K,), linear between stations."""
        s = np.asarray(chainage_m, dtype=float)
        return np.stack(
            [np.interp(s, self.chainage_m, self.points_map[:, i]) for i in range(3)], axis=1
        )


@dataclass(frozen=True, slots=True)
class WallCoordinates:
    """Each map point in pipe coordinates: chainage (m), clock (deg, [0, 360)), radius ρ (m), station."""

    chainage_m: FloatArray
    clock_deg: FloatArray
    rho_m: FloatArray
    station: IntArray


def _frames(points: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Arc length, unit tangents and gravity-up vectors of a polyline (M, 3)."""
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    t = np.gradient(points, s, axis=0)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    z = np.array([0.0, 0.0, 1.0])
    up = z - (t @ z)[:, None] * t
    norm = np.linalg.norm(up, axis=1)
    vertical = norm < 1e-6
    fallback = np.array([1.0, 0.0, 0.0]) - t[:, :1] * t
    up = np.where(vertical[:, None], fallback, up)
    up /= np.linalg.norm(up, axis=1, keepdims=True)
    return s, t, up


def _resample(points: FloatArray, step: float) -> FloatArray:
    """Points every ``step`` m of arc length along a polyline (K, 3), ends kept."""
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    n = max(int(np.ceil(s[-1] / step)), 1) + 1
    s_new = np.linspace(0.0, s[-1], n)
    return np.stack([np.interp(s_new, s, points[:, i]) for i in range(3)], axis=1)


def _make(points: FloatArray, radius: FloatArray | None = None) -> Centerline:
    s, t, up = _frames(points)
    r = np.full(len(s), np.nan) if radius is None else radius
    return Centerline(chainage_m=s, points_map=points, tangent=t, up=up, radius_m=r)


def project_points(centerline: Centerline, points_map: FloatArray) -> WallCoordinates:
    """Chainage, clock angle and radial distance of points (N, 3) about the nearest station."""
    _, k = cKDTree(centerline.points_map).query(points_map, workers=-1)
    v = points_map - centerline.points_map[k]
    t = centerline.tangent[k]
    along = np.einsum("ij,ij->i", v, t)
    d = v - along[:, None] * t
    up_c = np.einsum("ij,ij->i", d, centerline.up[k])
    right_c = np.einsum("ij,ij->i", d, centerline.right[k])
    clock = np.degrees(np.arctan2(right_c, up_c)) % 360.0
    return WallCoordinates(
        chainage_m=centerline.chainage_m[k] + along,
        clock_deg=clock,
        rho_m=np.linalg.norm(d, axis=1),
        station=k.astype(np.int64),
    )


#: 30° clock sectors a partly seen slice must fill to be centred (an arc of 90°)
_MIN_PARTIAL_SECTORS = 3


def _partial_centres(
    idx: IntArray,
    n_slices: int,
    theta_rad: FloatArray,
    rho_m: FloatArray,
    use: NDArray[np.bool_],
    radius_m: FloatArray,
    min_points: int,
    iterations: int = 6,
) -> FloatArray:
    """Centre offsets (S, 2) along (up, right) of slices seen on part of the clock; NaN elsewhere.

    A slice's points in its cross-section, ``q = ρ (cos θ, sin θ)`` (up, right),
    are fitted by a circle of the known radius ``radius_m[j]`` (m, from the
    neighbouring fully seen slices): Gauss–Newton on the residuals
    ``e = ‖q − c‖ − R`` over the centre ``c`` (2 parameters, well posed on an
    arc of 90° or more), Tukey-weighted (c = 4.685 × 1.4826·MAD of the slice's
    residuals) after the first round.  Slices with fewer than ``min_points``
    used points, fewer than ``_MIN_PARTIAL_SECTORS`` sectors or a non-finite
    radius get NaN.
    """
    ok = use & np.isfinite(rho_m) & (idx >= 0) & (idx < n_slices)
    j, th, r = idx[ok], theta_rad[ok], rho_m[ok]
    q = np.stack([r * np.cos(th), r * np.sin(th)], axis=1)
    sector = np.floor(th / (np.pi / 6)).astype(np.int64) % 12
    filled = np.bincount(j * 12 + sector, minlength=n_slices * 12).reshape(n_slices, 12)
    sectors = (filled > 0).sum(axis=1)
    fit = (np.bincount(j, minlength=n_slices) >= min_points) & (sectors >= _MIN_PARTIAL_SECTORS)
    fit &= np.isfinite(radius_m)
    c = np.zeros((n_slices, 2))
    w = np.ones(len(j))
    order = group_order(j, n_slices)  # the same slices every round
    for it in range(iterations):
        v = q - c[j]
        dist = np.maximum(np.linalg.norm(v, axis=1), 1e-9)
        e = dist - np.nan_to_num(radius_m)[j]
        if it > 0:
            scale = 1.4826 * group_median(np.abs(e), j, n_slices, order)
            u = e / (4.685 * np.maximum(np.nan_to_num(scale), 1e-6)[j])
            w = np.where(np.abs(u) < 1.0, (1.0 - u**2) ** 2, 0.0)
        g = -v / dist[:, None]  # ∂e/∂c
        n11, n12, n22 = (
            np.bincount(j, weights=w * a * b, minlength=n_slices)
            for a, b in ((g[:, 0], g[:, 0]), (g[:, 0], g[:, 1]), (g[:, 1], g[:, 1]))
        )
        b1, b2 = (np.bincount(j, weights=-w * g[:, i] * e, minlength=n_slices) for i in range(2))
        det = n11 * n22 - n12**2
        solvable = fit & (det > 1e-12 * np.maximum(n11 + n22, 1e-30) ** 2)
        step = (
            np.stack([n22 * b1 - n12 * b2, n11 * b2 - n12 * b1], axis=1)
            / np.where(det == 0, 1.0, det)[:, None]
        )
        c += np.where(solvable[:, None], step, 0.0)
        fit &= solvable
    return np.where(fit[:, None], c, np.nan)


def _initial_polyline(positions: FloatArray, points_map: FloatArray) -> FloatArray:
    """The trajectory (duplicates dropped), or the points' principal axis if it barely moved."""
    keep = np.concatenate([[True], np.linalg.norm(np.diff(positions, axis=0), axis=1) > 1e-3])
    path = positions[keep]
    if len(path) >= 2 and np.linalg.norm(path[-1] - path[0]) > 0.05:
        return path
    centroid = points_map.mean(axis=0)
    _, _, vt = np.linalg.svd(points_map - centroid, full_matrices=False)
    axis = vt[0] if len(path) < 2 or vt[0] @ (path[-1] - path[0]) >= 0 else -vt[0]
    return np.stack([centroid - 0.5 * axis, centroid + 0.5 * axis])


def _extend(line: Centerline, points_map: FloatArray, step: float) -> FloatArray:
    """Stations extended straight along the end tangents to cover every point's chainage."""
    s = project_points(line, points_map).chainage_m
    pts = line.points_map
    before = max(line.chainage_m[0] - s.min(), 0.0)
    after = max(s.max() - line.chainage_m[-1], 0.0)
    head = pts[0] - np.arange(np.ceil(before / step), 0, -1)[:, None] * step * line.tangent[0]
    tail = pts[-1] + np.arange(1, np.ceil(after / step) + 1)[:, None] * step * line.tangent[-1]
    return np.concatenate([head, pts, tail])


def build_centerline(
    positions_map: FloatArray,
    points_map: FloatArray,
    *,
    station_step_m: float = 0.05,
    slice_m: float | None = None,
    smooth_slices: int = 5,
    iterations: int = 4,
    min_points: int = 30,
    mask: NDArray[np.bool_] | None = None,
    init: Centerline | None = None,
) -> Centerline:
    """Estimate the pipe axis from map points (N, 3), starting from base positions (K, 3).

    See the module docstring for the method.  ``mask`` (N,) False leaves a
    point out of the fits (e.g. one on a deposit); ``init`` re-traces from an
    earlier centreline (the Fourier rounds only).  Chainage 0 stays at the
    first base position.  Raises :class:`InputError` for bad shapes and
    :class:`EstimationError` if fewer than two slices hold ``min_points`` points.
    """
    points_map = np.asarray(points_map, dtype=float)
    positions_map = np.asarray(positions_map, dtype=float)
    if points_map.ndim != 2 or points_map.shape[1] != 3 or len(points_map) < 2 * min_points:
        raise InputError(
            f"points_map must have shape (N>={2 * min_points}, 3), got {points_map.shape}"
        )
    if positions_map.ndim != 2 or positions_map.shape[1] != 3 or len(positions_map) == 0:
        raise InputError(
            f"trajectory positions must have shape (K>=1, 3), got {positions_map.shape}"
        )
    use = np.ones(len(points_map), dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
    if init is None:
        line = _make(_resample(_initial_polyline(positions_map, points_map), station_step_m))
        line = _make(_extend(line, points_map, station_step_m))
    else:
        line = _make(init.points_map)
    if slice_m is None:  # half the pipe radius (a tight elbow needs short slices), 2 … 10 cm
        rho = project_points(line, points_map[use][:: max(1, int(use.sum()) // 20000)]).rho_m
        slice_m = float(np.clip(0.5 * np.median(rho), 0.02, 0.1))
    for it in range(0 if init is None else 1, iterations):
        wc = project_points(line, points_map)
        s0 = wc.chainage_m.min()
        n_slices = int(np.floor((wc.chainage_m.max() - s0) / slice_m)) + 1
        idx = np.floor((wc.chainage_m - s0) / slice_m).astype(np.int64)
        s_mid = s0 + (np.arange(n_slices) + 0.5) * slice_m
        base = line.point_at(s_mid)
        k = np.clip(np.searchsorted(line.chainage_m, s_mid), 0, len(line.chainage_m) - 1)
        count = np.bincount(idx, weights=use.astype(float), minlength=n_slices)
        right = np.cross(line.tangent[k], line.up[k])
        if it == 0:
            sums = np.stack(
                [
                    np.bincount(idx, weights=points_map[:, i] * use, minlength=n_slices)
                    for i in range(3)
                ],
                1,
            )
            shift = sums / np.maximum(count, 1)[:, None] - base
            offset = np.stack(
                [np.einsum("ij,ij->i", shift, line.up[k]), np.einsum("ij,ij->i", shift, right)], 1
            )
            radius = np.full(n_slices, np.nan)
        else:
            theta = np.radians(wc.clock_deg)
            fit = fit_harmonics(
                idx, n_slices, theta, wc.rho_m, order=2, min_points=min_points, mask=use
            )
            offset, radius = fit.coeffs[:, 1:3].copy(), fit.coeffs[:, 0].copy()
            full = np.isfinite(radius)
            # partly seen slices: a circle of the neighbouring full slices' radius (each slice
            # is fitted on its own points alone, so only the other slices' points are passed)
            if np.count_nonzero(full) >= 2 and not full.all():
                r_near = np.interp(s_mid, s_mid[full], radius[full])
                sel = np.flatnonzero(use & ~full[idx])
                partial = _partial_centres(
                    idx[sel], n_slices, theta[sel], wc.rho_m[sel], use[sel], r_near, min_points
                )
                fill = ~full & np.isfinite(partial[:, 0])
                offset[fill], radius[fill] = partial[fill], r_near[fill]
        good = (count >= max(min_points, 0.5 * np.median(count[count > 0]))) & np.isfinite(
            offset[:, 0]
        )
        if np.count_nonzero(good) < 2:
            raise EstimationError(
                f"only {np.count_nonzero(good)} slices of {slice_m} m hold {min_points} map points; "
                "cannot trace the pipe axis"
            )
        offset[good] = median_filter(offset[good], size=(smooth_slices, 1), mode="nearest")
        centres = base + offset[:, :1] * line.up[k] + offset[:, 1:] * right
        sg, cg = s_mid[good], centres[good]
        if len(sg) >= smooth_slices:
            cg = savgol_filter(cg, smooth_slices, 2, axis=0, mode="interp")
        stations = _resample(cg, station_step_m)
        s_new, _, _ = _frames(stations)
        r_new = np.interp(s_new, sg - sg[0], radius[good]) if np.any(np.isfinite(radius)) else None
        line = _make(stations, r_new)
    first = project_points(line, positions_map[:1]).chainage_m[0]
    return Centerline(
        chainage_m=line.chainage_m - first,
        points_map=line.points_map,
        tangent=line.tangent,
        up=line.up,
        radius_m=line.radius_m,
    )
