"""Axial signature of one LiDAR keyframe: where along the pipe axis its wall has features.

A straight pipe's wall tells a pose nothing along the axis, but a forward
LiDAR sees the wall's features (a joint gap, a junction's edge, a dent's
rim, the end of the pipe) from metres away, and the same feature from many
keyframes.  This module reduces a keyframe's points to a 1-D profile along
its fitted axis; :mod:`pipeslam.estimation.axial_links` matches two profiles.

The profile is the point density along the axis.  With ``d`` the unit axis in
the base frame (pointing forward, ``d_x ≥ 0``), each point near the wall
(radial residual ``|e_i| < band_rel · R``) has the axial coordinate

    s_i = d · p_i      (measured from the foot of the base origin on the axis),

so a wall feature at a fixed place in the pipe moves in ``s`` exactly by the
base's own travel along the axis.  So does the far end of the wall band where
a deflected joint turns the wall out of it; the near end of the view (set by
the field of view) and the scan pattern stay at the same ``s`` and match only
at a zero shift, which the linker never searches.  Points are counted in bins of ``bin_m``
anchored at ``s = 0`` (bin ``b`` covers ``[b·bin_m, (b+1)·bin_m)``), counts
``n_b``; the smooth part of the density (it falls with range, and follows the
scanner's pattern) is a running mean ``μ_b`` over ``trend_m``, and the
standardised contrast of a bin is, Poisson-like,

    z_b = (n_b − μ_b) / √μ_b     (bins with μ_b < min_count are left out, z = 0).

A joint gap is a hole a few mm wide (the rays grazing the wall are shadowed
by its near edge) and a pile on its far face: |z| of 2–4 in a handful of
bins, seen from 0.7–2.5 m.  Most bins are noise, so the signature keeps only
what stands out, soft-thresholded at ``threshold`` (in σ):

    ẑ_b = sign(z_b) · max(|z_b| − threshold, 0).

For pure noise ``E[ẑ²] ≈ 0.046`` at a threshold of 1.5, so two unrelated
profiles correlate to almost nothing; the profile is stored sparse (the
non-zero bins only).

Measured (``/tmp`` scripts against ``truth.tum``, pairs 0.5–1.35 m apart,
links as :mod:`pipeslam.estimation.axial_links` makes them):

* the keyframe's 1 cm voxel centroids (``LidarKeyframe.points_base``,
  ~13k points), sewer-32 (tuning; min score 40, ratio 0.45): 375 links,
  error rms 0.35 mm, max 1.1 mm, but nearly all from the far end of the wall
  band (the pipe's end, seen from up to 7 m: 98 % of the correlation in 40
  sampled links came from the profile's last 0.1 m); the joints alone gave
  no reliable link: the voxel centroids smear their 5–10 mm hole;
* the keyframe's points before voxelisation (~46k), a 3.5 m sewer stretch
  across its 15 cm slip (``sewer --seed 7 --set robot.start_m=12.8
  robot.travel_m=3.5``): 110 links from keyframe 4 on, joints included,
  error rms 0.76 mm, max 2.2 mm (min score 10, ratio 0.45).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import uniform_filter1d

from pipeslam.errors import InputError

__all__ = ["AxialProfile", "axial_profile"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class AxialProfile:
    """A keyframe's sparse axial signature (see the module docstring).

    ``bins`` (M,) int64 absolute bin indices (bin ``b`` covers
    ``[b·bin_m, (b+1)·bin_m)`` of ``s``, metres along ``direction_base`` from
    the base origin's foot on the axis), increasing; ``scores`` (M,) the
    soft-thresholded contrasts ``ẑ_b`` there (σ units); ``direction_base`` (3,)
    the unit axis in the base frame; ``extent_m`` the ``s`` range of the bins
    dense enough to be judged (``μ_b ≥ min_count``), metres.
    """

    bin_m: float
    bins: NDArray[np.int64]
    scores: FloatArray
    direction_base: FloatArray
    extent_m: tuple[float, float]

    @property
    def energy(self) -> float:
        """``Σ ẑ_b²``: how much the profile stands out of its own noise (0 for a featureless wall)."""
        return float(self.scores @ self.scores)


def axial_profile(
    points_base: FloatArray,
    point_base: FloatArray,
    direction_base: FloatArray,
    radius_m: float,
    *,
    bin_m: float = 0.0025,
    trend_m: float = 0.05,
    min_count: float = 3.0,
    threshold: float = 1.5,
    band_rel: float = 0.2,
    near_trim_m: float = 0.1,
) -> AxialProfile | None:
    """The axial signature of a keyframe's points about its fitted axis.

    Parameters
    ----------
    points_base : array, shape (N, 3)
        The keyframe's points in its base frame, m.
    point_base, direction_base : array, shape (3,)
        A point on the fitted axis and its direction (base frame); the
        direction is flipped to point forward (``d_x ≥ 0``) and normalised.
    radius_m : float
        The fitted radius; points within ``band_rel · radius_m`` of the wall count.
    bin_m, trend_m, min_count, threshold, band_rel
        Bin length (m), running-mean window of the density trend (m), smallest
        trend a bin is judged at (points per bin), soft threshold (σ), wall band.
    near_trim_m : float
        Length of the first judged stretch left out (m): where the view of the
        wall begins is fixed to the sensor, and its edge only adds noise.

    Returns
    -------
    AxialProfile or None
        None when no bin is dense enough to be judged.
    """
    p = np.asarray(points_base, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise InputError(f"axial profile needs points of shape (N, 3), got shape {p.shape}")
    d = np.asarray(direction_base, dtype=float)
    d = d / np.linalg.norm(d)
    if d[0] < 0.0:
        d = -d
    if not (bin_m > 0.0 and trend_m >= 3.0 * bin_m and radius_m > 0.0):
        raise InputError(f"axial profile: bin {bin_m} m, trend {trend_m} m (>= 3 bins) and radius {radius_m} m")
    rel = p - np.asarray(point_base, dtype=float)
    along = rel @ d
    radial = np.sqrt(np.maximum(np.einsum("ij,ij->i", rel, rel) - along**2, 0.0)) - radius_m
    s = (p @ d)[np.abs(radial) < band_rel * radius_m]
    if len(s) == 0:
        return None
    b = np.floor(s / bin_m).astype(np.int64)
    b0 = int(b.min())
    counts = np.bincount(b - b0).astype(float)
    window = max(3, round(trend_m / bin_m) | 1)
    trend = uniform_filter1d(counts, size=window, mode="constant")
    judged = trend >= min_count
    if not judged.any():
        return None
    first = int(np.argmax(judged))
    judged[first : first + round(near_trim_m / bin_m)] = False  # the view's near edge is fixed to the sensor
    if not judged.any():
        return None
    z = np.zeros_like(counts)
    z[judged] = (counts[judged] - trend[judged]) / np.sqrt(trend[judged])
    soft = np.sign(z) * np.maximum(np.abs(z) - threshold, 0.0)
    keep = np.flatnonzero(soft)
    idx = np.flatnonzero(judged)
    extent = ((b0 + idx[0]) * bin_m, (b0 + idx[-1] + 1) * bin_m)
    return AxialProfile(bin_m, (keep + b0).astype(np.int64), soft[keep], d, extent)
