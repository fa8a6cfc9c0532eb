"""Reflections and inward deviations along one laser ring.

In front of obstacles a stretch of the ring can be imaged further out than
the wall (a reflection of the laser off the obstacle lands on the wall
beyond it): triangulated, those points lie outside the pipe.  They are found
by their signed residual eᵢ (point-to-wall distance, + outward) against a
robust fit of the frame, ordered by image angle around the ring:

* the ring is cut into **segments** wherever the residual jumps by more than
  t between neighbours (a reflection is imaged on another surface, so its
  ends are discontinuous; a bend, a junction's branch wall or an oval wall
  bulge out smoothly and stay in one segment with the wall);
* a point is a **seed** when eᵢ > t and, if earlier frames' fits are given,
  the median of its residuals against them is > t as well (it stands out
  from the current frame *and* from the recent past; a change of the whole
  pipe moves the current fit with it);
* a reflection is every segment (circular, in ring order) of which at least
  half the points are seeds: the whole stretch goes, edges included.

Inward stretches (eᵢ < −t, grown to the neighbours with eᵢ < −t/2) are obstacles or deposits:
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


def _circular_labels(mask: BoolArray) -> tuple[NDArray[np.intp], int]:
    """Labels 1..k of the contiguous runs of ``mask``, a run across the seam being one run."""
    if mask.all():
        return np.ones(mask.shape[0], dtype=np.intp), 1
    shift = int(np.argmin(mask))  # a False entry: no run crosses the rotated seam
    labels, k = ndimage.label(np.roll(mask, -shift))
    return np.roll(labels, shift), int(k)


def _grow_circular(seed: BoolArray, weak: BoolArray) -> BoolArray:
    """Contiguous runs of ``weak | seed`` (wrapping around the ring) that contain a ``seed``."""
    if not seed.any():
        return np.zeros(seed.shape[0], dtype=bool)
    labels, _ = _circular_labels(weak | seed)
    hit = np.unique(labels[seed])
    return np.isin(labels, hit[hit > 0])


def _segments(e: FloatArray, cut_m: float) -> NDArray[np.intp]:
    """Segment labels (N,) of a ring cut wherever |eᵢ − eᵢ₋₁| > cut_m (circular)."""
    cut = np.abs(e - np.roll(e, 1)) > cut_m
    if not cut.any():
        return np.zeros(e.shape[0], dtype=np.intp)
    shift = int(np.argmax(cut))  # rotate so that a segment starts at index 0
    return np.roll(np.cumsum(np.roll(cut, -shift)) - 1, shift)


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
        Points of rejected outward segments.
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
    labels = _segments(e, threshold_m)
    seed_share = np.bincount(labels, weights=seed) / np.bincount(labels)
    reflection = seed_share[labels] >= 0.5
    inward = _grow_circular(e < -threshold_m, e < -0.5 * threshold_m)
    return reflection, inward
