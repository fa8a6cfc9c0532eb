"""Batched robust Fourier fits of the wall radius ρ(θ) in slices along the pipe.

In a slice across the pipe, the wall's radial distance from the (approximate)
axis is modelled as a short Fourier series of the clock angle θ::

    ρ(θ) = a₀ + Σ_{k=1..K} (a_k cos kθ + b_k sin kθ)

``a₀`` is the mean radius, ``(a₁, b₁)`` the offset of the true centre from the
provisional axis along (up, right), and ``(a₂, b₂)`` the ovality.  All slices
are solved at once from per-slice normal equations accumulated with
``np.add.reduceat`` over the points in slice order (no loop over points), re-weighted with Tukey's biweight
(c = 4.685 × the slice's 1.4826·MAD scale, capped at twice the median scale
of all slices so that a slice largely covered by a defect cannot widen its
own acceptance band).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "HarmonicFit",
    "design_matrix",
    "evaluate",
    "fit_harmonics",
    "group_median",
    "group_order",
]

FloatArray = NDArray[np.floating[Any]]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

_TUKEY_C = 4.685
_MAD = 1.4826
#: groups of at least this many values on average are medianed by selection, not one sort
_SELECT_MIN_MEAN = 64


@dataclass(frozen=True, slots=True)
class HarmonicFit:
    """Per-slice Fourier coefficients with their precision.

    ``coeffs`` (S, 2K+1) ordered ``[a₀, a₁, b₁, …, a_K, b_K]`` (m), NaN for a
    slice that had too few points; ``cov`` (S, 2K+1, 2K+1) their covariance
    ``σ₀² (AᵀWA)⁻¹`` (m²); ``scale`` (S,) the robust residual scale (m);
    ``count`` (S,) points with non-zero weight; ``weights`` (N,) final weights.
    """

    coeffs: FloatArray
    cov: FloatArray
    scale: FloatArray
    count: IntArray
    weights: FloatArray


def design_matrix(theta_rad: FloatArray, order: int) -> FloatArray:
    """Columns ``[1, cos θ, sin θ, …, cos Kθ, sin Kθ]``; θ (N,) → (N, 2K+1)."""
    cols = [np.ones_like(theta_rad)]
    for k in range(1, order + 1):
        cols += [np.cos(k * theta_rad), np.sin(k * theta_rad)]
    return np.stack(cols, axis=1)


def evaluate(coeffs: FloatArray, theta_rad: FloatArray) -> FloatArray:
    """ρ(θ) of per-point coefficient rows: coeffs (N, 2K+1), θ (N,) → (N,)."""
    order = (coeffs.shape[1] - 1) // 2
    return np.einsum("ij,ij->i", design_matrix(theta_rad, order), coeffs)


def group_order(groups: IntArray, n_groups: int) -> IntArray:
    """Indices that sort ``groups`` (N,) by group id, each group's points in their original order.

    Passed to :func:`group_median` as ``order``, it spares the sort when the
    same groups are medianed again (the rounds of a robust fit).
    """
    small = groups.astype(np.int16) if n_groups <= np.iinfo(np.int16).max else groups
    return np.argsort(small, kind="stable")  # a radix sort for 16-bit ids


def group_median(
    values: FloatArray,
    groups: IntArray,
    n_groups: int,
    order: IntArray | None = None,
    *,
    grouped: bool = False,
) -> FloatArray:
    """Median of ``values`` (N,) within each group id of ``groups`` (N,) in [0, n_groups); NaN if empty.

    Few large groups (a mean of at least ``_SELECT_MIN_MEAN`` values each,
    e.g. the slices of a wall fit): the values are ordered by group once (a
    radix sort) and each group's upper middle order statistic is selected
    (``np.partition``, linear time), the lower one being the largest value left
    of it.  Many small groups (grid cells): one sort
    by (group, value).  Both give the same order statistics, so the same medians.
    ``order``, if given, is :func:`group_order` of ``groups`` (used by the first way only);
    ``grouped`` says ``groups`` is already non-decreasing (the first way then skips the reordering).
    """
    out = np.full(n_groups, np.nan)
    if values.size == 0:
        return out
    n = values.size
    counts = np.bincount(groups, minlength=n_groups)
    starts = np.cumsum(counts) - counts
    has = counts > 0
    if np.count_nonzero(has) * _SELECT_MIN_MEAN <= n:
        if grouped:
            v = values
        else:
            v = values[group_order(groups, n_groups) if order is None else order]
        for g in np.flatnonzero(has):
            c, s0 = int(counts[g]), int(starts[g])
            lo, hi = (c - 1) // 2, c // 2
            part = np.partition(v[s0 : s0 + c], hi)  # one kth: 5x faster than (lo, hi)
            below = part[:hi].max() if lo < hi else part[hi]  # the lo-th: the largest below hi
            out[g] = 0.5 * (below + part[hi])
        return out
    # sort by (group, value) as one int64 key: group · N + the value's rank (4x faster than
    # lexsort; equal values may swap ranks, which leaves every median unchanged)
    rank = np.empty(n, dtype=np.int64)
    rank[np.argsort(values)] = np.arange(n)
    order = np.argsort(groups.astype(np.int64) * n + rank)
    v = values[order]
    lower = starts[has] + (counts[has] - 1) // 2
    upper = starts[has] + counts[has] // 2
    out[has] = 0.5 * (v[lower] + v[upper])
    return out


def fit_harmonics(
    slice_index: IntArray,
    n_slices: int,
    theta_rad: FloatArray,
    rho_m: FloatArray,
    *,
    order: int = 2,
    mask: BoolArray | None = None,
    min_points: int = 30,
    min_sectors: int = 8,
    iterations: int = 4,
) -> HarmonicFit:
    """Robust per-slice least squares of ρ(θ) (see module docstring).

    Parameters
    ----------
    slice_index : (N,) int
        Slice of each point, in [0, n_slices); points outside are ignored.
    theta_rad, rho_m : (N,) float
        Clock angle (rad, 0 = top, clockwise looking along travel) and radial distance (m).
    order : int
        Highest harmonic K.
    mask : (N,) bool, optional
        False excludes a point (e.g. a point flagged anomalous).
    min_points : int
        Slices with fewer weighted points get NaN coefficients.
    min_sectors : int
        ... and so do slices whose points (masked or not) fill fewer of the
        twelve 30° clock sectors (a partly seen section does not fix its harmonics),
        slices left with fewer than 35 % of the median slice's unmasked points,
        and slices whose robust fit rejects more than half of their points.
    iterations : int
        Tukey re-weighting rounds after the first unweighted solve.
    """
    n_par = 2 * order + 1
    valid = (slice_index >= 0) & (slice_index < n_slices) & np.isfinite(rho_m)
    idx = np.where(valid, slice_index, 0)
    sector = np.floor(theta_rad / (np.pi / 6)).astype(np.int64) % 12
    filled = np.bincount(idx[valid] * 12 + sector[valid], minlength=n_slices * 12)
    sectors = (filled.reshape(n_slices, 12) > 0).sum(axis=1)
    if mask is not None:
        valid &= mask
    n_valid = np.bincount(idx[valid], minlength=n_slices)
    typical = np.median(n_valid[n_valid > 0]) if np.any(n_valid > 0) else 0.0
    supported = (n_valid >= 0.35 * typical) & (sectors >= min_sectors)
    # every per-point array below is in slice order (a stable sort: each slice's points keep
    # their order, so every per-slice sum adds the same values in the same order as unsorted),
    # each slice one contiguous segment for np.add.reduceat; the weights are put back at the end
    slice_order = group_order(idx, n_slices)
    idx, valid = idx[slice_order], valid[slice_order]
    rho = rho_m[slice_order]
    A = design_matrix(theta_rad[slice_order], order)  # (N, 2K+1)
    per_slice = np.bincount(idx, minlength=n_slices)
    seen = per_slice > 0
    starts = (np.cumsum(per_slice) - per_slice)[seen]
    w = valid.astype(float)
    coeffs = np.full((n_slices, n_par), np.nan)
    cov = np.full((n_slices, n_par, n_par), np.nan)
    scale = np.full(n_slices, np.nan)
    count = np.zeros(n_slices, dtype=np.int64)
    iu, ju = np.triu_indices(n_par)
    # the per-point products of the normal equations, one contiguous row per term:
    # Aᵢ·Aⱼ (upper triangle) then Aᵢ·ρ; each round only reweights them
    A_rows = A.T.copy()  # (2K+1, N), one contiguous row per column of A
    n_tri = len(iu)
    terms = np.empty((n_tri + n_par, len(idx)))  # filled row by row: no temporaries of this size
    for row, (i, j) in enumerate(zip(iu, ju, strict=True)):
        np.multiply(A_rows[i], A_rows[j], out=terms[row])
    np.multiply(A_rows, np.nan_to_num(rho), out=terms[n_tri:])
    del A_rows
    weighted = np.empty_like(terms)
    valid_idx = idx[valid]  # the median's groups, already in group order, the same every round
    for it in range(iterations + 1):
        N = np.zeros((n_slices, n_par, n_par))
        sums = np.zeros((n_slices, len(terms)))
        np.multiply(terms, w, out=weighted)
        sums[seen] = np.add.reduceat(weighted, starts, axis=1).T
        N[:, iu, ju] = sums[:, :n_tri]
        N[:, ju, iu] = sums[:, :n_tri]
        b = sums[:, n_tri:]
        count = np.bincount(idx, weights=(w > 0).astype(float), minlength=n_slices).astype(np.int64)
        ok = supported & (count >= max(min_points, n_par + 1)) & (count >= 0.5 * n_valid)
        ok[ok] = np.linalg.cond(N[ok]) < 1e8
        coeffs[:] = np.nan
        if np.any(ok):
            coeffs[ok] = np.linalg.solve(N[ok], b[ok][..., None])[..., 0]
        resid = rho - np.einsum("ij,ij->i", A, np.repeat(np.nan_to_num(coeffs), per_slice, axis=0))
        resid = np.where(valid & np.repeat(ok, per_slice), resid, np.nan)
        scale = _MAD * group_median(np.abs(resid[valid]), valid_idx, n_slices, grouped=True)
        if it == iterations:
            w_sum = np.bincount(idx, weights=w, minlength=n_slices)
            r2 = np.bincount(idx, weights=w * np.nan_to_num(resid) ** 2, minlength=n_slices)
            dof = np.maximum(w_sum - n_par, 1.0)
            s0 = r2 / dof
            cov[:] = np.nan
            if np.any(ok):
                cov[ok] = np.linalg.inv(N[ok]) * s0[ok, None, None]
            break
        typical = float(np.nanmedian(scale)) if np.any(np.isfinite(scale)) else np.inf
        capped = np.minimum(scale, 2.0 * typical)  # a slice full of defect is not noisier
        u = resid / (_TUKEY_C * np.repeat(np.maximum(capped, 1e-6), per_slice))
        w = np.where(np.abs(u) < 1.0, (1.0 - u**2) ** 2, 0.0)
        w = np.where(valid & np.isfinite(w), w, 0.0)
    weights = np.empty_like(w)
    weights[slice_order] = w
    return HarmonicFit(coeffs=coeffs, cov=cov, scale=scale, count=count, weights=weights)
