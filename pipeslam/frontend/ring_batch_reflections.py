"""Reflections and inward stretches of many rings at once.

The rules of :mod:`pipeslam.frontend.ring_reflections`, for F frames with
N image angles each, vectorised over frames and points.  A frame's valid
points, in ring order (by image angle), form a circle; invalid points are
skipped, so each point's neighbour is the previous *valid* point around the
ring:

* segments: the ring is cut wherever |eᵢ − eᵢ₋₁| > t (t per frame); the run
  across the seam is one segment;
* seeds: eᵢ > t, and the median of the point's residuals against the
  previous frames' fits > t where they are given;
* reflection: every segment of which at least half the points are seeds;
* inward: circular runs of eᵢ < −t/2 that hold a point with eᵢ < −t.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["reject_reflections_batch", "ring_order"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.intp]


def ring_order(angles_rad: FloatArray, valid: BoolArray) -> IntArray:
    """(F, N) column order putting each row's valid points first, by image angle."""
    return np.argsort(np.where(valid, angles_rad, np.inf), axis=1, kind="stable")


def _run_labels(mask: BoolArray, n: IntArray, starts: BoolArray) -> IntArray:
    """Global labels (F, N) of circular runs among the first ``n`` entries of each row.

    ``starts`` marks where a new run begins (only read where ``mask``); a
    run that reaches the row's last valid entry continues into its first
    run when both ends are in ``mask`` and the first entry starts no run.
    Entries outside ``mask`` or past ``n`` get label −1.
    """
    F, N = mask.shape
    inside = np.arange(N)[None, :] < n[:, None]
    mask = mask & inside
    local = np.cumsum(starts & mask, axis=1)  # run number within the row, 1..k
    last = local[np.arange(F), np.maximum(n - 1, 0)]
    first_continues = mask[:, 0] & ~starts[:, 0]  # row starts inside a run that began at the end
    local = np.where(first_continues[:, None] & (local == 0), last[:, None], local)
    return np.where(mask, np.arange(F)[:, None] * (N + 1) + local, -1)


def reject_reflections_batch(
    residual_m: FloatArray,
    threshold_m: FloatArray,
    n_valid: IntArray,
    history_median_m: FloatArray | None = None,
) -> tuple[BoolArray, BoolArray]:
    """Reflection and inward masks (F, N) of rings already in ring order.

    Parameters
    ----------
    residual_m : (F, N) signed distance from each frame's fit (m, + outward),
        valid points first (see :func:`ring_order`); entries past ``n_valid`` are ignored.
    threshold_m : (F,) wall half-band t per frame (m).
    n_valid : (F,) valid points per row.
    history_median_m : (F, N), optional
        Median residual of each point against the previous frames' fits
        (+inf where there is none: no constraint); needed only where eᵢ > t.
    """
    F, N = residual_m.shape
    cols = np.arange(N)[None, :]
    inside = cols < n_valid[:, None]
    e = np.where(inside, residual_m, 0.0)
    t = threshold_m[:, None]
    prev = np.where(cols == 0, np.maximum(n_valid - 1, 0)[:, None], cols - 1)
    e_prev = np.take_along_axis(e, prev, axis=1)
    seed = (e > t) & inside
    if history_median_m is not None:
        seed &= history_median_m > t
    cut = np.abs(e - e_prev) > t
    no_cut = ~(cut & inside).any(axis=1)
    cut[:, 0] |= no_cut  # a ring without a cut is one segment starting at its first point
    segment = _run_labels(inside, n_valid, cut)
    flat = np.where(inside, segment, F * (N + 1))
    size = np.bincount(flat.ravel(), minlength=F * (N + 1) + 1)
    seeds = np.bincount(flat.ravel(), weights=seed.ravel(), minlength=F * (N + 1) + 1)
    share = seeds / np.maximum(size, 1)
    reflection = (share[flat] >= 0.5) & inside
    strong, weak = (e < -t) & inside, (e < -0.5 * t) & inside
    run = weak | strong
    run_prev = np.take_along_axis(run, prev, axis=1)
    starts = run & ~(run_prev & (n_valid[:, None] > 1))
    all_run = (run | ~inside).all(axis=1)
    starts[:, 0] |= all_run  # a ring that is one run: it starts at its first point
    runs = _run_labels(run, n_valid, starts)
    flat_runs = np.where(run, runs, F * (N + 1))
    hits = np.bincount(flat_runs.ravel(), weights=strong.ravel(), minlength=F * (N + 1) + 1)
    inward = (hits[flat_runs] > 0) & run
    return reflection, inward
