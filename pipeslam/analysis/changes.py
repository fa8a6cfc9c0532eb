"""Steps in a profile series (ovality, diameter) along the pipe: where one pipe gives way to another.

A pipe run is laid from pieces, and a piece that is oval (or of another
diameter) changes the profile in a step at each of its joints.  The series is
first median-filtered over ``blip_slices`` (a dent's or a joint's one or two
disturbed slices are not a pipe), then binary segmentation finds the steps:
over a stretch of n slices the split k (both sides at least ``min_slices``)
with the largest

    t_k = |mean(v₁..v_k) − mean(v_{k+1}..v_n)| / (σ̂ √(1/k + 1/(n − k)))

is a step when t_k ≥ ``threshold`` and the step itself is at least
``min_step``; both sides are then searched again.  Means, not medians: an
oval pipe in the middle of a stretch is a minority on either side of its
first split and would leave the medians level.  σ̂ is the robust
(1.4826·MAD) spread of the raw series' successive differences over √2, so
the steps themselves do not inflate it, floored at ``min_step`` / ``threshold``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import median_filter

__all__ = ["change_points"]

FloatArray = NDArray[np.floating[Any]]


def _best_split(v: FloatArray, min_slices: int) -> tuple[int, float, float]:
    """(k, |mean step|, √(1/k + 1/(n−k))) of the split with the largest scaled mean step."""
    n = len(v)
    k = np.arange(min_slices, n - min_slices + 1)
    csum = np.concatenate([[0.0], np.cumsum(v)])
    step = np.abs(csum[k] / k - (csum[n] - csum[k]) / (n - k))
    factor = np.sqrt(1.0 / k + 1.0 / (n - k))
    best = int(np.argmax(step / factor))
    return int(k[best]), float(step[best]), float(factor[best])


def change_points(
    chainage_m: FloatArray,
    values: FloatArray,
    *,
    min_slices: int,
    threshold: float,
    min_step: float,
    blip_slices: int = 5,
) -> list[float]:
    """Chainages (m, sorted) where ``values`` steps (see module docstring).

    ``chainage_m`` (S,) are slice centres in increasing order and ``values``
    (S,) the series (NaN slices are left out); a step is reported halfway
    between the last slice before it and the first after.
    """
    ok = np.isfinite(values) & np.isfinite(chainage_m)
    s, raw = np.asarray(chainage_m, dtype=float)[ok], np.asarray(values, dtype=float)[ok]
    if len(raw) < 2 * min_slices:
        return []
    diffs = np.diff(raw)
    sigma = 1.4826 * float(np.median(np.abs(diffs - np.median(diffs)))) / np.sqrt(2.0)
    sigma = max(sigma, min_step / threshold)
    v = median_filter(raw, size=blip_slices, mode="nearest")
    out: list[float] = []
    stack = [(0, len(v))]
    while stack:
        lo, hi = stack.pop()
        if hi - lo < 2 * min_slices:
            continue
        k, step, factor = _best_split(v[lo:hi], min_slices)
        if step >= min_step and step / (sigma * factor) >= threshold:
            out.append(0.5 * (s[lo + k - 1] + s[lo + k]))
            stack += [(lo, lo + k), (lo + k, hi)]
    return sorted(out)
