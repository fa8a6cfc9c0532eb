"""Where a keyframe's pipe wall ends along the axis: the rim of an open end, as a measurement.

The LiDAR front end calls a keyframe's shape ``end`` when its wall stops
abruptly well inside the range gate (:mod:`pipeslam.frontend.local_fit`).
The rim's axial position is then measured from the wall points (base frame)
along the fitted axis (point ``p₀``, unit direction ``d`` pointing forward):
with ``s_i = d·(x_i − p₀)`` and the wall cut into ``n_sectors`` clock sectors
about the axis, in each sector the wall's last point ``s_max`` falls short
of the rim by the sampling gap ``g``, for evenly spread points exponential
with the mean spacing ``1/λ`` of that sector's last points, estimated from
its ``k`` = ``tail_points`` largest ``s`` as ``(s_(1) − s_(k)) / (k − 1)``.
Each sector's rim is

    ŝ = s_max + ln 2 · (s_(1) − s_(k)) / (k − 1),

whose median over the sectors holding at least ``min_points`` points is
unbiased for exact points whatever the density (the median of ``−g`` is
``−ln 2 / λ``; the raw maxima sat 2–6 mm short at 1–2 m on ``lab``).  Real
points are not exact: near the rim a ray runs almost along the wall, so its
range noise moves the point along the axis, and the maximum of noisy points
overshoots the rim by more where they are dense.  That median read 2.0 mm/m
of range short on ``lab`` (rim 2.2 → 1.0 m ahead), leaving the encoder's
scale 0.2 % off; with the simulator's range noise off, −0.2 mm/m.  So the
rim is the maximum-likelihood edge of a noise-smoothed step fitted to the
sectors' last points (:func:`_noisy_edge`, started at that median): −0.2
mm/m with the noise on.  Its σ is the sectors' spread ``std(ŝ)/√n`` (the
likelihood pools the sectors as a mean does; a rim not cut square, or a
stop that is not a rim, shows as a large spread), floored at
``sigma_floor_m``.  The measurement is the axis
point ``q = p₀ + ρ̂ d`` at that rim ``ρ̂``, in the base frame (:mod:`pipeslam.factors.pipe_end`).

The wall points are the keyframe's deskewed points before voxelising
(:func:`rim_wall_points`), not its voxel centroids: a centroid sits inside its
voxel by however many points the rim left in it, which is no gap statistic.
Measured against ``truth.tum`` on ``lab`` seeds 50 and 51 (14 keyframes each,
rim 0.7–2.2 m ahead): with 1 cm centroids the rim's error about its mean had
a spread of 1.5 and 2.0 mm and drifted with range by −1.9 and −4.4 mm per m
(a scale error of 0.2–0.4 %, as large as the encoder's), with the raw points
0.6 and 0.8 mm and −0.8 and −1.2 mm per m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize
from scipy.special import log_ndtr, ndtr

from pipeslam.errors import InputError

__all__ = ["RimMeasurement", "rim_measurement", "rim_wall_points"]

FloatArray = NDArray[np.float64]
EDGE_POINTS = 40  # a sector's last points in the rim's likelihood


@dataclass(frozen=True, slots=True)
class RimMeasurement:
    """The rim seen from one keyframe: axis point ``q_base`` (3,) m, ``direction_base`` (3,), ``sigma_axial_m``."""

    q_base: FloatArray
    direction_base: FloatArray
    sigma_axial_m: float
    n_sectors: int


def rim_wall_points(
    raw_base: FloatArray,
    wall_base: FloatArray,
    point_base: FloatArray,
    direction_base: FloatArray,
    radius_m: float,
    *,
    band_m: float,
    reach_m: float,
) -> FloatArray:
    """The raw points of the wall the keyframe's fit labelled, for :func:`rim_measurement`.

    A raw point (base frame, (M, 3)) is on the wall when its distance from
    the fitted axis is within ``band_m`` of ``radius_m`` and its axial
    coordinate ``s = d·(x − p₀)`` is at most ``reach_m`` beyond the last
    labelled wall point's (``wall_base`` (N, 3), e.g. voxel centroids of
    ``reach_m`` size): what lies farther (an end wall behind the rim, the
    pipe beyond a joint's turn) was not labelled wall and stays out.
    """
    raw = np.asarray(raw_base, dtype=float)
    wall = np.asarray(wall_base, dtype=float)
    if raw.ndim != 2 or raw.shape[1] != 3 or wall.ndim != 2 or wall.shape[1] != 3 or len(wall) == 0:
        raise InputError(f"rim_wall_points needs (M, 3) and non-empty (N, 3) points, got {raw.shape}, {wall.shape}")
    p0 = np.asarray(point_base, dtype=float)
    d = np.asarray(direction_base, dtype=float)
    d = d / np.linalg.norm(d)
    rel = raw - p0
    s = rel @ d
    radial = np.linalg.norm(rel - s[:, None] * d, axis=1)
    last = float(((wall - p0) @ d).max())
    return raw[(np.abs(radial - radius_m) <= band_m) & (s <= last + reach_m)]


def rim_measurement(
    wall_base: FloatArray,
    point_base: FloatArray,
    direction_base: FloatArray,
    *,
    tail_points: int,
    n_sectors: int,
    min_sectors: int,
    min_points: int,
    sigma_floor_m: float,
) -> RimMeasurement | None:
    """The rim's axis point from a keyframe's wall points, or None when too few sectors see it.

    Parameters
    ----------
    wall_base : ndarray, shape (N, 3)
        The keyframe's pipe-wall points in the base frame (m).
    point_base, direction_base : ndarray, shape (3,)
        The fitted axis in the base frame: a point (m) and a direction (either sign).
    tail_points : int
        ``k``: a sector's last points whose spacing sets its gap (at least 2).
    n_sectors, min_sectors, min_points : int
        Clock sectors about the axis; how many must hold ``max(min_points, k)`` wall points.
    sigma_floor_m : float
        Smallest σ of the rim's axial position (m).
    """
    pts = np.asarray(wall_base, dtype=float)
    p0 = np.asarray(point_base, dtype=float)
    d = np.asarray(direction_base, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3 or p0.shape != (3,) or d.shape != (3,):
        raise InputError(
            f"rim_measurement needs (N, 3), (3,), (3,); got {pts.shape}, {p0.shape}, {d.shape}"
        )
    d = d / np.linalg.norm(d)
    if d[0] < 0.0:
        d = -d
    rel = pts - p0
    s = rel @ d
    across = rel - s[:, None] * d
    e1 = np.cross(d, [0.0, 0.0, 1.0]) if abs(d[2]) < 0.9 else np.cross(d, [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    clock = np.arctan2(across @ np.cross(d, e1), across @ e1)
    sector = np.floor((clock + np.pi) / (2.0 * np.pi) * n_sectors).astype(np.int64) % n_sectors
    if tail_points < 2:
        raise InputError(f"rim_measurement needs tail_points >= 2, got {tail_points}")
    order = np.lexsort((s, sector))  # by sector, then by s
    count = np.bincount(sector, minlength=n_sectors)
    last = np.cumsum(count) - 1  # index in `order` of each sector's largest s
    ok = count >= max(min_points, tail_points)
    if ok.sum() < min_sectors:
        return None
    s_sorted = s[order]
    s_max = s_sorted[last[ok]]
    s_k = s_sorted[last[ok] - (tail_points - 1)]
    s_hat = s_max + np.log(2.0) * (s_max - s_k) / (tail_points - 1)
    rim = _noisy_edge(s_sorted, last[ok], count[ok], float(np.median(s_hat)))
    # the pooled likelihood averages the sectors, as a mean of their rims would
    sigma = max(float(np.std(s_hat)) / np.sqrt(ok.sum()), sigma_floor_m)
    return RimMeasurement(p0 + rim * d, d, sigma, int(ok.sum()))


def _noisy_edge(s_sorted: FloatArray, last: NDArray[np.int64], count: NDArray[np.int64], start: float) -> float:
    """Maximum-likelihood rim of the sectors' last points, for points noisy along the axis.

    Each sector's last ``K`` = :data:`EDGE_POINTS` points (fewer where it has
    fewer) above its ``K``-th, ``x₀``, are an inhomogeneous Poisson process of
    density ``λ_j Φ((ρ − s)/σ)``: a step at the rim ``ρ`` smoothed by the points'
    noise along the axis ``σ`` (a ray near the rim runs almost along the wall, so
    its range noise moves the point along the axis).  With ``λ_j`` profiled out
    (``λ_j = n_j / I_j``, ``I_j = σ (u Φ(u) + φ(u))``, ``u = (ρ − x₀)/σ``) the
    negative log-likelihood

        Σᵢ −ln Φ((ρ − sᵢ)/σ) + Σ_j n_j ln I_j

    is minimised over ``ρ`` and ``ln σ`` (Nelder–Mead from ``start``).  The
    maximum of noisy points overshoots the rim by more where they are dense:
    on ``lab`` the gap-corrected maxima read 2.0 mm/m of range short between
    2.2 and 1.0 m, this estimate −0.2 mm/m.
    """
    points, x0, n = [], [], []
    for end, c in zip(last, count, strict=True):
        k = int(min(c, EDGE_POINTS))
        points.append(s_sorted[end - k + 2 : end + 1])  # the k − 1 points above the k-th
        x0.append(s_sorted[end - k + 1])
        n.append(k - 1)
    pts = np.concatenate(points)
    x0_a, n_a = np.asarray(x0), np.asarray(n, dtype=float)

    def nll(params: FloatArray) -> float:
        rho, sigma = params[0], np.exp(params[1])
        u = (rho - x0_a) / sigma
        integral = sigma * (u * ndtr(u) + np.exp(-0.5 * u * u) / np.sqrt(2.0 * np.pi))
        return float(-np.sum(log_ndtr((rho - pts) / sigma)) + n_a @ np.log(np.maximum(integral, 1e-300)))

    best = min(
        (minimize(nll, np.array([start, np.log(s0)]), method="Nelder-Mead",
                  options={"xatol": 1e-7, "fatol": 1e-9, "maxiter": 1000}) for s0 in (1e-3, 5e-3)),
        key=lambda r: r.fun,
    )
    return float(best.x[0]) if np.isfinite(best.fun) else start
