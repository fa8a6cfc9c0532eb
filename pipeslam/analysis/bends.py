"""Bends from the centreline's curvature.

The curvature at chainage s is estimated over a baseline of ±L
(``bend_window_m``; by default twice the pipe radius, 5 … 25 cm): κ(s) = ∠(t(s − L), t(s + L)) / 2L.  Runs of stations
with κ above ``bend_min_curvature_per_m`` are bend candidates; within a run
the bend spans the stations with κ ≥ κ_max / 2 (for an arc longer than 2L that
is the arc itself).  Its angle α is the turn between the tangents before and
after the run, and its clock position the direction the axis turns towards
(the inside of the bend).

Where and how tight it is come from the straight axes on either side, not
from the curvature's half-maximum (which a trace smoothed through the elbow
shifts): lines fitted to the stations within ``_LEG_M`` before and after the
run (from a window's length beyond it) meet, or pass closest, at the vertex V.
A circular arc of radius R tangent to both lines keeps its middle at
``d = R (sec(α/2) − 1)`` from V, so R = d / (sec(α/2) − 1), d being the
distance from V to the traced axis, and its tangent points lie
``R tan(α/2)`` before and after V.  The bend's middle is then
``s_V − R (tan(α/2) − α/2)`` (``s_V`` the vertex's chainage along the incoming
line; the correction is ≈ d·α/3, so R's error barely moves it) and its length
the arc, Rα.  A bend without two legs of stations falls back on the
half-maximum span (radius = its length over α).
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import label

from pipeslam.analysis.anomalies import Anomaly
from pipeslam.analysis.centerline import Centerline
from pipeslam.config import AnalysisConfig

__all__ = ["bends_within_pipe", "curvature", "detect_bends"]


def _tangent_at(cl: Centerline, s: np.ndarray) -> np.ndarray:
    t = np.stack([np.interp(s, cl.chainage_m, cl.tangent[:, i]) for i in range(3)], axis=1)
    return t / np.linalg.norm(t, axis=1, keepdims=True)


def curvature(cl: Centerline, window_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """κ (M,) in 1/m at each station (NaN within ``window_m`` of the ends), and t(s ∓ L) (M, 3) each."""
    s = cl.chainage_m
    t_minus, t_plus = _tangent_at(cl, s - window_m), _tangent_at(cl, s + window_m)
    angle = np.arccos(np.clip(np.einsum("ij,ij->i", t_minus, t_plus), -1.0, 1.0))
    kappa = angle / (2.0 * window_m)
    inside = (s - window_m >= s[0]) & (s + window_m <= s[-1])
    return np.where(inside, kappa, np.nan), t_minus, t_plus


_LEG_M = 0.4  # length of centreline fitted as each straight leg of a bend (m)


def _line(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares line through points (K, 3): a point on it and its unit direction (first → last)."""
    centre = points.mean(axis=0)
    direction = np.linalg.svd(points - centre, full_matrices=False)[2][0]
    return centre, direction if direction @ (points[-1] - points[0]) >= 0 else -direction


def _vertex_arc(
    cl: Centerline, s_in: float, s_out: float, angle: float
) -> tuple[float, float] | None:
    """The bend's middle chainage and arc radius from its legs (see module docstring), or None."""
    s = cl.chainage_m
    before = (s >= s_in - _LEG_M) & (s <= s_in)
    after = (s >= s_out) & (s <= s_out + _LEG_M)
    if np.count_nonzero(before) < 3 or np.count_nonzero(after) < 3 or angle <= 0.0:
        return None
    p0, u0 = _line(cl.points_map[before])
    p1, u1 = _line(cl.points_map[after])
    w = p0 - p1
    b = float(u0 @ u1)
    denom = 1.0 - b * b
    if denom < 1e-9:
        return None
    t0 = (b * (u1 @ w) - (u0 @ w)) / denom  # closest points p0 + t0 u0, p1 + t1 u1
    t1 = ((u1 @ w) - b * (u0 @ w)) / denom
    vertex = 0.5 * (p0 + t0 * u0 + p1 + t1 * u1)
    last = int(np.flatnonzero(before)[-1])
    s_vertex = float(s[last] + (vertex - cl.points_map[last]) @ u0)
    d = float(np.min(np.linalg.norm(cl.points_map - vertex, axis=1)))
    half = 0.5 * angle
    radius = d / (1.0 / np.cos(half) - 1.0)
    return s_vertex - radius * float(np.tan(half) - half), float(radius)


def detect_bends(cl: Centerline, cfg: AnalysisConfig) -> list[Anomaly]:
    """Bends of at least ``bend_min_angle_deg`` along the centreline (see module docstring)."""
    if len(cl.chainage_m) < 3:
        return []
    radius = float(np.nanmedian(cl.radius_m)) if np.any(np.isfinite(cl.radius_m)) else 0.125
    window = (
        cfg.bend_window_m
        if cfg.bend_window_m is not None
        else float(np.clip(2.0 * radius, 0.05, 0.25))
    )
    kappa, t_minus, t_plus = curvature(cl, window)
    runs, n = label(np.nan_to_num(kappa) > cfg.bend_min_curvature_per_m)
    s = cl.chainage_m
    bends: list[Anomaly] = []
    for k in range(1, n + 1):
        idx = np.flatnonzero(runs == k)
        half = idx[kappa[idx] >= 0.5 * np.nanmax(kappa[idx])]
        turn_in, turn_out = t_minus[idx[0]], t_plus[idx[-1]]
        angle = float(np.arccos(np.clip(turn_in @ turn_out, -1.0, 1.0)))
        if np.degrees(angle) < cfg.bend_min_angle_deg:
            continue
        start, end = float(s[half[0]]), float(s[half[-1]])
        length = max(end - start, 2.0 * window)
        mid = 0.5 * (start + end)
        arc = _vertex_arc(cl, float(s[idx[0]]) - window, float(s[idx[-1]]) + window, angle)
        if arc is not None and abs(arc[0] - mid) < length:  # the legs' vertex, unless far off
            mid, length = arc[0], arc[1] * angle
        m = int(np.argmin(np.abs(s - mid)))
        inward = turn_out - turn_in
        inward -= (inward @ cl.tangent[m]) * cl.tangent[m]
        clock = float(np.degrees(np.arctan2(inward @ cl.right[m], inward @ cl.up[m])) % 360.0)
        bends.append(
            Anomaly(
                "bend",
                mid,
                clock,
                0.0,
                length,
                360.0,  # the whole section turns
                mid - length / 2,
                mid + length / 2,
                {"bend_angle_deg": float(np.degrees(angle)), "bend_radius_m": length / angle},
            )
        )
    return bends


def bends_within_pipe(bends: list[Anomaly], ends_m: list[float]) -> list[Anomaly]:
    """The bends whose middle is not beyond the farthest pipe end in ``ends_m`` (chainages, m).

    Past the end there is no pipe to turn: a curvature traced there is the
    wall behind an open end, or the edge of the view (the 450 mm sewer
    variant reported a 24° "bend" 7 cm past its end).
    """
    if not ends_m:
        return bends
    last = max(ends_m)
    return [b for b in bends if b.chainage_m <= last]
