"""Deviation of every map point from the local clean wall, and the unrolled wall grid.

The clean-wall reference is the robust Fourier section of each profile slice
(:func:`pipeslam.analysis.harmonics.fit_harmonics`, anomalous points masked),
interpolated linearly in chainage between slice centres::

    deviation_i = ρ_ref(s_i, θ_i) − ρ_i        (m, positive into the pipe)

The unrolled wall is a chainage × clock grid of cell medians of the deviation
(cells of ``grid_step_m`` × ``grid_clock_deg``), NaN where a cell holds no
point, a median-filtered and a smoothed version (wrapping around the clock).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import gaussian_filter, label, median_filter

from pipeslam.analysis.harmonics import HarmonicFit, evaluate, fit_harmonics, group_median

__all__ = ["SliceSections", "WallGrid", "fit_sections", "reference_radius", "wall_grid"]

FloatArray = NDArray[np.floating[Any]]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True, slots=True)
class SliceSections:
    """Profile slices: centres (S,) m, edges from ``s0_m`` every ``step_m``, their Fourier fits
    and the running-median ``reference`` coefficients (S, 2K+1) of the clean wall."""

    chainage_m: FloatArray
    s0_m: float
    step_m: float
    fit: HarmonicFit
    reference: FloatArray

    def index(self, chainage_m: FloatArray) -> NDArray[np.int64]:
        """Slice of each chainage (may fall outside [0, S))."""
        return np.floor((chainage_m - self.s0_m) / self.step_m).astype(np.int64)


@dataclass(frozen=True, slots=True)
class WallGrid:
    """Unrolled wall: cell medians ``deviation_m`` (S, C), ``smoothed_m`` (S, C), ``count`` (S, C).

    ``sharp_m`` is the cell medians after a 3-cell median filter around the
    clock (isolated outlier cells removed, edges kept); ``smoothed_m`` its
    normalised Gaussian smoothing (σ = 0.7 rows × 1 column), each cell
    weighted by its count over the median count (capped at 1).

    Row i spans chainage ``s0_m + i·step_m`` … ``+ step_m``; column j spans
    clock ``j·clock_step_deg`` … ``+ clock_step_deg``.  ``support`` (S, C) is the
    smoothed fraction of occupied cells (0 = a hole in the data).
    """

    s0_m: float
    step_m: float
    clock_step_deg: float
    deviation_m: FloatArray
    smoothed_m: FloatArray
    sharp_m: FloatArray
    count: NDArray[np.int64]
    support: FloatArray

    @property
    def chainage_m(self) -> FloatArray:
        """(S,) chainage of each row's centre."""
        return self.s0_m + (np.arange(self.deviation_m.shape[0]) + 0.5) * self.step_m

    def surveyed_rows(self) -> tuple[int, int]:
        """First and last row of the longest run of rows at least half occupied (0, 0 if none)."""
        runs, n = label(np.mean(self.count > 0, axis=1) >= 0.5)
        if n == 0:
            return 0, 0
        longest = int(np.argmax(np.bincount(runs.ravel())[1:])) + 1
        rows = np.flatnonzero(runs == longest)
        return int(rows[0]), int(rows[-1])

    def surveyed_span(self) -> tuple[float, float]:
        """Chainage (m) where the surveyed wall begins and ends (see :meth:`surveyed_rows`)."""
        first, last = self.surveyed_rows()
        return self.s0_m + first * self.step_m, self.s0_m + (last + 1) * self.step_m

    @property
    def clock_deg(self) -> FloatArray:
        """(C,) clock angle of each column's centre."""
        return (np.arange(self.deviation_m.shape[1]) + 0.5) * self.clock_step_deg


def fit_sections(
    chainage_m: FloatArray,
    clock_deg: FloatArray,
    rho_m: FloatArray,
    *,
    step_m: float,
    order: int,
    mask: BoolArray | None,
    min_points: int,
    reference_slices: int,
    local_centre: bool,
) -> SliceSections:
    """Robust Fourier sections in slices of ``step_m`` from the smallest chainage.

    The clean-wall reference is the running median of each coefficient over
    ``reference_slices`` valid slices, so one slice spoiled by a defect that
    escaped the mask does not become the reference; with ``local_centre`` the
    centre offsets (a₁, b₁) are each slice's own (once defects are masked, the
    slice's centre is trusted over its neighbours').
    """
    s0 = float(np.floor(chainage_m.min() / step_m) * step_m)
    n = int(np.floor((chainage_m.max() - s0) / step_m)) + 1
    idx = np.floor((chainage_m - s0) / step_m).astype(np.int64)
    fit = fit_harmonics(
        idx, n, np.radians(clock_deg), rho_m, order=order, mask=mask, min_points=min_points
    )
    good = np.isfinite(fit.coeffs[:, 0])
    reference = np.full_like(fit.coeffs, np.nan)
    if np.any(good):
        reference[good] = median_filter(
            fit.coeffs[good], size=(reference_slices, 1), mode="nearest"
        )
        if local_centre:
            reference[:, 1:3] = fit.coeffs[:, 1:3]
    return SliceSections(
        chainage_m=s0 + (np.arange(n) + 0.5) * step_m,
        s0_m=s0,
        step_m=step_m,
        fit=fit,
        reference=reference,
    )


def reference_radius(
    sections: SliceSections, chainage_m: FloatArray, clock_deg: FloatArray
) -> FloatArray:
    """Clean-wall ρ_ref(s, θ) (N,), coefficients linear in s between valid slice centres."""
    c = sections.reference
    good = np.isfinite(c[:, 0])
    if not np.any(good):
        return np.full(len(chainage_m), np.nan)
    coeffs = np.stack(
        [np.interp(chainage_m, sections.chainage_m[good], c[good, j]) for j in range(c.shape[1])],
        axis=1,
    )
    return evaluate(coeffs, np.radians(clock_deg))


def wall_grid(
    chainage_m: FloatArray,
    clock_deg: FloatArray,
    deviation_m: FloatArray,
    *,
    step_m: float,
    clock_step_deg: float,
) -> WallGrid:
    """Cell medians of the deviation on the unrolled wall, and their smoothed version."""
    s0 = float(np.floor(chainage_m.min() / step_m) * step_m)
    n_s = int(np.floor((chainage_m.max() - s0) / step_m)) + 1
    n_c = round(360.0 / clock_step_deg)
    i = np.floor((chainage_m - s0) / step_m).astype(np.int64)
    j = np.floor(clock_deg / clock_step_deg).astype(np.int64) % n_c
    cell = i * n_c + j
    ok = np.isfinite(deviation_m)
    med = group_median(deviation_m[ok], cell[ok], n_s * n_c).reshape(n_s, n_c)
    count = np.bincount(cell[ok], minlength=n_s * n_c).reshape(n_s, n_c)
    occupied = np.isfinite(med)
    modes = ("nearest", "wrap")
    padded = np.pad(np.where(occupied, med, 0.0), ((0, 0), (1, 1)), mode="wrap")
    sharp = median_filter(padded, size=(1, 3), mode="nearest")[:, 1:-1]
    full = max(float(np.median(count[occupied])), 1.0) if np.any(occupied) else 1.0
    weight = np.clip(count / full, 0.0, 1.0)
    num = gaussian_filter(np.where(occupied, sharp * weight, 0.0), (0.7, 1.0), mode=modes)
    den = gaussian_filter(weight, (0.7, 1.0), mode=modes)
    smoothed = np.where(den > 0.05, num / np.maximum(den, 1e-12), np.nan)
    support = gaussian_filter(occupied.astype(float), (0.7, 1.0), mode=modes)
    return WallGrid(
        s0_m=s0,
        step_m=step_m,
        clock_step_deg=360.0 / n_c,
        deviation_m=med,
        smoothed_m=smoothed,
        sharp_m=np.where(occupied, sharp, np.nan),
        count=count,
        support=support,
    )
