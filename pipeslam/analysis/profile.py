"""The diameter profile: per slice of ``profile_step_m``, diameter ± σ, ovality, capacity loss.

From a slice's clean section ρ(θ) = a₀ + Σ (a_k cos kθ + b_k sin kθ) (anomalies
masked; :mod:`pipeslam.analysis.deviation`):

- diameter D = 2a₀ (the mean diameter), σ_D = 2 σ(a₀) from the fit's covariance;
- the diameter through the axis in direction θ is ρ(θ) + ρ(θ + π) =
  2(a₀ + Σ_{k even} a_k cos kθ + b_k sin kθ) (odd harmonics, i.e. an off-centre
  axis, cancel); D_max and D_min are its extremes over θ and
  ovality = (D_max − D_min) / D_mean with D_mean = (D_max + D_min) / 2;
- capacity loss = 1 − A / A_ref, the share of the clean section's area
  A_ref = ½∫ρ_ref² dθ taken by flagged inward anomalies:
  ΔA = Σ_cells (ρ_ref·δ − δ²/2) Δθ over cells with deviation δ > 0, averaged
  over the grid rows inside the slice.

Inside a bend (a slice overlapping a bend's extent ``[start_m, end_m]``) the
wall is a torus, not a straight cylinder, and a sensor that cannot see the
bend's inner wall leaves the section half fitted: the slice is marked
``in_bend`` = 1 and its diameter, σ, ovality and extremes are NaN (masked).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pipeslam.analysis.anomalies import Anomaly
from pipeslam.analysis.deviation import SliceSections, WallGrid
from pipeslam.analysis.harmonics import design_matrix

__all__ = ["PROFILE_COLUMNS", "Profile", "compute_profile"]

FloatArray = NDArray[np.floating[Any]]

PROFILE_COLUMNS = (
    "chainage_m",
    "diameter_m",
    "diameter_sigma_m",
    "ovality",
    "min_diameter_m",
    "max_diameter_m",
    "capacity_loss",
    "n_points",
    "in_bend",
)


@dataclass(frozen=True, slots=True)
class Profile:
    """Per-slice columns (all (S,)); NaN where a slice had too few points or lies in a bend.

    ``in_bend`` is 1.0 for a slice overlapping a bend (its section masked), else 0.0.
    """

    chainage_m: FloatArray
    diameter_m: FloatArray
    diameter_sigma_m: FloatArray
    ovality: FloatArray
    min_diameter_m: FloatArray
    max_diameter_m: FloatArray
    capacity_loss: FloatArray
    n_points: NDArray[np.int64]
    in_bend: FloatArray

    def table(self) -> FloatArray:
        """(S, 9) array in :data:`PROFILE_COLUMNS` order."""
        return np.stack(
            [np.asarray(getattr(self, c), dtype=float) for c in PROFILE_COLUMNS], axis=1
        )


def _through_axis(coeffs: FloatArray, n_angles: int = 180) -> FloatArray:
    """Diameters (S, n_angles) through the axis at θ ∈ [0, π) from the even harmonics."""
    order = (coeffs.shape[1] - 1) // 2
    theta = np.linspace(0.0, np.pi, n_angles, endpoint=False)
    A = design_matrix(theta, order)
    even = np.zeros(coeffs.shape[1], dtype=bool)
    even[0] = True
    for k in range(2, order + 1, 2):
        even[2 * k - 1 : 2 * k + 1] = True
    return 2.0 * (np.where(even, coeffs, 0.0) @ A.T)


def compute_profile(
    sections: SliceSections,
    grid: WallGrid,
    flagged: NDArray[np.bool_],
    bends: Sequence[Anomaly] = (),
) -> Profile:
    """The profile of every slice (see module docstring); slices overlapping ``bends`` are masked."""
    lo = sections.chainage_m - 0.5 * sections.step_m
    hi = sections.chainage_m + 0.5 * sections.step_m
    in_bend = np.zeros(len(lo), dtype=bool)
    for b in bends:
        in_bend |= (hi > b.start_m) & (lo < b.end_m)
    c = np.where(in_bend[:, None], np.nan, sections.fit.coeffs)
    d_theta = _through_axis(c)
    d_max, d_min = d_theta.max(axis=1), d_theta.min(axis=1)
    ovality = (d_max - d_min) / (0.5 * (d_max + d_min))
    a0 = c[:, 0]
    dev = np.where(flagged & (grid.deviation_m > 0), grid.deviation_m, 0.0)
    rows = np.floor((grid.chainage_m - sections.s0_m) / sections.step_m).astype(np.int64)
    rho_ref = a0[np.clip(rows, 0, len(a0) - 1)]
    dtheta = np.radians(grid.clock_step_deg)
    row_loss = ((rho_ref[:, None] * dev - 0.5 * dev**2).sum(axis=1) * dtheta) / (np.pi * rho_ref**2)
    inside = (rows >= 0) & (rows < len(a0)) & np.isfinite(row_loss)
    loss_sum = np.bincount(rows[inside], weights=row_loss[inside], minlength=len(a0))
    loss_n = np.bincount(rows[inside], minlength=len(a0))
    capacity = np.where(loss_n > 0, loss_sum / np.maximum(loss_n, 1), np.nan)
    return Profile(
        chainage_m=sections.chainage_m,
        diameter_m=2.0 * a0,
        diameter_sigma_m=np.where(in_bend, np.nan, 2.0 * np.sqrt(sections.fit.cov[:, 0, 0])),
        ovality=ovality,
        min_diameter_m=d_min,
        max_diameter_m=d_max,
        capacity_loss=np.where(np.isfinite(a0), capacity, np.nan),
        n_points=sections.fit.count,
        in_bend=in_bend.astype(float),
    )
