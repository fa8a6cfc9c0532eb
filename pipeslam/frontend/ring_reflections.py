"""Reflections and inward deviations along one laser ring.

In front of obstacles a stretch of the ring can be imaged further out than
the wall (a reflection of the laser off the obstacle lands on the wall
beyond it): triangulated, those points lie outside the pipe.  They are found
by their signed residual eᵢ (point-to-wall distance, + outward) against a
robust fit of the frame, ordered by image angle around the ring:

* a point is a **seed** when eᵢ > t, and, if earlier frames' fits are given,
  also the median of its residuals against those fits is > t (a stretch
  that stands out from the current frame *and* from the recent past; a
  change of the whole pipe moves the current fit with it and is not a
  reflection);
* a reflection is every contiguous stretch (circular, in ring order) of
  points with eᵢ > t/2 that holds a seed (hysteresis, so the edges of a
  stretch go with it).

Inward stretches (eᵢ < −t, grown the same way) are obstacles or deposits:
they are kept but flagged, so the pipe fit leaves them out and the anomaly
stage can see them.  The band t = max(t_min, k·σ̂) with σ̂ = 1.4826·MAD(e)
(:func:`deviation_threshold`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

__all__ = ["deviation_threshold", "reject_reflections"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def deviation_threshold(residual_m: ArrayLike, sigma_factor: float, min_m: float) -> float:
    """Wall half-band t = max(min_m, k·1.4826·MAD(e)) in metres from residuals (N,)."""
    e = np.asarray(residual_m, dtype=float)
    e = e[np.isfinite(e)]
    if e.size == 0:
        return float(min_m)
    mad = float(np.median(np.abs(e - np.median(e))))
    return max(float(min_m), sigma_factor * 1.4826 * mad)


def _grow_circular(seed: BoolArray, weak: BoolArray) -> BoolArray:
    """Contiguous runs of ``weak`` (wrapping around the ring) that contain a ``seed``."""
    n = seed.shape[0]
    if n == 0 or not seed.any():
        return np.zeros(n, dtype=bool)
    weak3 = np.tile(weak | seed, 3)
    labels, _ = ndimage.label(weak3)
    hit = np.unique(labels[np.tile(seed, 3)])
    grown = np.isin(labels, hit[hit > 0])
    return grown[n : 2 * n]


def reject_reflections(
    residual_m: ArrayLike,
    threshold_m: float,
    *,
    history_residual_m: ArrayLike | None = None,
) -> tuple[BoolArray, BoolArray]:
    """Flag outward stretches (reflections) and inward stretches (obstacles) of one ring.

    Parameters
    ----------
    residual_m : array-like, shape (N,)
        Signed point-to-wall distance of the ring's points in ring order
        (m, + outward) against a robust fit of this frame.
    threshold_m : float
        The wall half-band t (m), e.g. from :func:`deviation_threshold`.
    history_residual_m : array-like, shape (K, N), optional
        Residuals of the same points against the K previous frames' fits
        (NaN allowed); a seed must stand out from their median too.

    Returns
    -------
    reflection : ndarray of bool, shape (N,)
        Points of rejected outward stretches.
    inward : ndarray of bool, shape (N,)
        Points of inward stretches (kept, not wall).
    """
    e = np.asarray(residual_m, dtype=float)
    seed = e > threshold_m
    if history_residual_m is not None:
        hist = np.asarray(history_residual_m, dtype=float).reshape(-1, e.shape[0])
        has = np.isfinite(hist).any(axis=0)
        med = np.full(e.shape[0], np.inf)  # no history for a point: no constraint
        med[has] = np.nanmedian(hist[:, has], axis=0)
        seed &= med > threshold_m
    reflection = _grow_circular(seed, e > 0.5 * threshold_m)
    inward = _grow_circular(e < -threshold_m, e < -0.5 * threshold_m)
    return reflection, inward
