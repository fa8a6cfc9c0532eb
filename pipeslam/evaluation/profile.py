"""Is the profile's per-slice diameter σ honest?  Each clean slice scored against the truth.

profile.csv gives each slice's mean diameter D̂ and its 1σ ``diameter_sigma_m``
(the report draws ±2σ).  For each slice whose centre lies on a true straight
piece, outside a bend (``in_bend``), and farther than ``margin_m`` plus half its
length from every true anomaly (a dent or a joint is no clean wall):

    error = D̂ − D(s),   z = error / σ

with D(s) the piece's true diameter, linear from ``diameter_m`` at its start to
``diameter_end_m`` at its end.  An honest σ gives rms(z) ≈ 1 and |z| ≤ 2 for
about 95 % of the slices.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["profile_consistency"]

FloatArray = NDArray[np.floating[Any]]


def _true_diameter(s: FloatArray, pieces: Sequence[Mapping[str, Any]]) -> FloatArray:
    """D(s) (m) on straight pieces, NaN elsewhere."""
    out = np.full(len(s), np.nan)
    for piece in pieces:
        if piece.get("kind") != "straight" or piece.get("diameter_m") is None:
            continue
        s0, s1 = float(piece["start_m"]), float(piece["end_m"])
        d0 = float(piece["diameter_m"])
        d1 = float(piece.get("diameter_end_m") or d0)
        on = (s >= s0) & (s < s1)
        out[on] = d0 + (d1 - d0) * (s[on] - s0) / max(s1 - s0, 1e-12)
    return out


def profile_consistency(
    profile: Mapping[str, FloatArray] | None,
    pieces: Sequence[Mapping[str, Any]],
    anomalies: Sequence[Mapping[str, Any]],
    margin_m: float = 0.15,
) -> dict[str, Any] | None:
    """The clean slices' diameter errors in their own σ (see module docstring).

    ``profile`` maps profile.csv's columns (``chainage_m``, ``diameter_m``,
    ``diameter_sigma_m``, optionally ``in_bend``) to arrays, or is None;
    ``pieces`` and ``anomalies`` are truth.json's (chainages and lengths in m).

    Returns None without a profile or its σ column, else ``slices`` (scored),
    ``error_mean_m``, ``error_rmse_m``, ``sigma_median_m``, ``rms_z`` and
    ``within_2sigma`` (the share with |z| ≤ 2); the last five are null with no
    slice scored.
    """
    if profile is None or "diameter_m" not in profile or "diameter_sigma_m" not in profile:
        return None
    s = np.asarray(profile["chainage_m"], dtype=float)
    d = np.asarray(profile["diameter_m"], dtype=float)
    sigma = np.asarray(profile["diameter_sigma_m"], dtype=float)
    in_bend = np.asarray(profile.get("in_bend", np.zeros_like(s)), dtype=float)
    truth = _true_diameter(s, pieces)
    clean = np.isfinite(d) & np.isfinite(sigma) & (sigma > 0) & np.isfinite(truth) & (in_bend == 0)
    for a in anomalies:
        half = 0.5 * float(a.get("length_m") or 0.0) + margin_m
        clean &= np.abs(s - float(a["chainage_m"])) > half
    error = d[clean] - truth[clean]
    z = error / sigma[clean]
    if not len(z):
        return {"slices": 0} | dict.fromkeys(
            ("error_mean_m", "error_rmse_m", "sigma_median_m", "rms_z", "within_2sigma")
        )
    return {
        "slices": len(z),
        "error_mean_m": float(error.mean()),
        "error_rmse_m": float(np.sqrt(np.mean(error**2))),
        "sigma_median_m": float(np.median(sigma[clean])),
        "rms_z": float(np.sqrt(np.mean(z**2))),
        "within_2sigma": float(np.mean(np.abs(z) <= 2.0)),
    }
