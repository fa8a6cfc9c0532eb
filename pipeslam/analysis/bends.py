"""Bends from the centreline's curvature.

The curvature at chainage s is estimated over a baseline of ±L
(``bend_window_m``; by default twice the pipe radius, 5 … 25 cm): κ(s) = ∠(t(s − L), t(s + L)) / 2L.  Runs of stations
with κ above ``bend_min_curvature_per_m`` are bend candidates; within a run
the bend spans the stations with κ ≥ κ_max / 2 (for an arc longer than 2L that
is the arc itself).  Its angle is the turn between the tangents before and
after the run, its radius the span's length over the angle, and its clock
position the direction the axis turns towards (the inside of the bend).
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import label

from pipeslam.analysis.anomalies import Anomaly
from pipeslam.analysis.centerline import Centerline
from pipeslam.config import AnalysisConfig

__all__ = ["curvature", "detect_bends"]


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
                0.0,
                mid - length / 2,
                mid + length / 2,
                {"bend_angle_deg": float(np.degrees(angle)), "bend_radius_m": length / angle},
            )
        )
    return bends
