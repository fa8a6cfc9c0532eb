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

and the rim is the median ``ŝ`` over the sectors holding at least
``min_points`` points: the median of ``−g`` over the sectors is
``−ln 2 / λ``, so the median is unbiased whatever the density (the raw
maxima sat 2–6 mm short at 1–2 m on ``lab``, where the scan gets sparse).
Its σ is the sectors' spread ``1.25·std(ŝ)/√n`` (a median's; a rim not cut
square, or a stop that is not a rim, shows as a large spread), floored at
``sigma_floor_m``.  The measurement is the axis
point ``q = p₀ + ŝ d`` in the base frame (:mod:`pipeslam.factors.pipe_end`).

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

from pipeslam.errors import InputError

__all__ = ["RimMeasurement", "rim_measurement", "rim_wall_points"]

FloatArray = NDArray[np.float64]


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
    rim = float(np.median(s_hat))
    sigma = max(1.2533 * float(np.std(s_hat)) / np.sqrt(ok.sum()), sigma_floor_m)  # σ of a median
    return RimMeasurement(p0 + rim * d, d, sigma, int(ok.sum()))
