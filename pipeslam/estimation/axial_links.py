"""Long-baseline axial links: two keyframes' wall signatures matched along the pipe axis.

Between a keyframe ``k`` and an earlier keyframe ``j`` that saw the same
stretch of wall, the shift ``Δ`` (m) that lines up their axial profiles
(:mod:`pipeslam.frontend.axial_profile`) is base ``k``'s position along the
axis relative to base ``j``'s.  With the sparse signatures ``ẑ^j`` and ``ẑ^k``
(bins of ``h`` metres) the match score of an integer shift ``m`` is their
correlation,

    G(m) = Σ_b ẑ^j_{b+m} · ẑ^k_b,

computed from the non-zero bins only (the histogram of their index
differences weighted by the products: about 10⁴ pairs, no FFT needed),
over ``|m·h − Δ₀| ≤ search_m`` around the shift ``Δ₀`` predicted by the current
estimate.  A link is made only when the best shift ``m*`` is distinct:

* ``G(m*) ≥ min_score`` (for two featureless walls ``G`` has a spread of about
  ``0.046 √B`` over ``B`` common bins: about 1.3 for 2 m of wall at 2.5 mm), and
* every shift more than ``exclusion_m`` away scores at most ``max_ratio · G(m*)``
  (a wall with no feature, or with two look-alike features in the window,
  gives no link: never a confident one).

The shift is refined by the parabola through ``G(m*−1), G(m*), G(m*+1)``:
``Δ = (m* + δ) h`` with ``δ = (G₊ − G₋) / (2κh²)``, ``κ`` below.  Its σ
comes from the peak's curvature ``κ = −(G₋ − 2G₀ + G₊) / h²`` as
``σ = max(sigma_floor_m, sigma_scale / √κ)``; ``G`` is not a log-likelihood,
so ``sigma_scale`` is calibrated against ground truth (on the tuning
missions only, see :class:`pipeslam.config.EstimatorConfig`'s ``axial_``
keys).  A link whose profile ``k`` also enters ``L − 1`` other links of the
same keyframe shares its noise with them: each link's σ is multiplied by
``√L`` so the keyframe's links together claim no more than one would.

The links enter the graph as axial-shift factors
(:func:`pipeslam.factors.axial.make_axial_shift_factor`) with a robust kernel.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import TYPE_CHECKING

import gtsam
import numpy as np
from numpy.typing import NDArray

from pipeslam.config import EstimatorConfig
from pipeslam.errors import ConfigError, InputError
from pipeslam.estimation.slip_hypotheses import AxialLinkRecord
from pipeslam.factors.axial import make_axial_shift_factor
from pipeslam.factors.keys import X
from pipeslam.frontend.axial_profile import AxialProfile, axial_profile

if TYPE_CHECKING:
    from pipeslam.frontend.local_fit import LocalPipeFit

__all__ = ["AxialLinker", "AxialShift", "keyframe_profile", "make_axial_linker", "match_profiles"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class AxialShift:
    """A matched pair: ``shift_m`` of the later base along the earlier one's axis, its ``sigma_m``,
    the peak score ``score`` and the best score elsewhere as a share of it, ``ratio``."""

    shift_m: float
    sigma_m: float
    score: float
    ratio: float


def match_profiles(
    earlier: AxialProfile,
    later: AxialProfile,
    predicted_shift_m: float,
    *,
    search_m: float,
    min_score: float,
    max_ratio: float,
    exclusion_m: float,
    sigma_scale: float,
    sigma_floor_m: float,
) -> AxialShift | None:
    """The shift lining up ``later``'s profile with ``earlier``'s (see the module docstring), or None.

    ``predicted_shift_m`` is ``Δ₀``, metres along ``earlier.direction_base``;
    both profiles must have the same bin length.
    """
    h = earlier.bin_m
    if later.bin_m != h:
        raise InputError(f"axial profiles binned at {earlier.bin_m} and {later.bin_m} m: they must share a bin")
    half = int(np.ceil(search_m / h))
    m0 = round(predicted_shift_m / h)
    if len(later.bins) == 0:
        return None
    lo, hi = np.searchsorted(earlier.bins, [later.bins[0] + m0 - half - 1, later.bins[-1] + m0 + half + 2])
    e_bins, e_scores = earlier.bins[lo:hi], earlier.scores[lo:hi]  # the earlier bins any searched shift reaches
    diff = np.subtract.outer(e_bins, later.bins) - (m0 - half - 1)  # G(m) at index m - m0 + half + 1
    inside = (diff >= 0) & (diff < 2 * half + 3)
    if not inside.any():
        return None
    products = np.multiply.outer(e_scores, later.scores)
    G = np.bincount(diff[inside], weights=products[inside], minlength=2 * half + 3)
    core = G[1:-1]  # the searched shifts; the two ends only serve the parabola
    i = int(np.argmax(core))
    best = float(core[i])
    if not best >= min_score:
        return None
    far = np.abs(np.arange(len(core)) - i) > round(exclusion_m / h)
    other = float(core[far].max(initial=0.0))
    ratio = max(other, 0.0) / best
    if ratio > max_ratio:
        return None
    g_minus, g0, g_plus = G[i], G[i + 1], G[i + 2]
    curvature = -(g_minus - 2.0 * g0 + g_plus)
    delta = 0.5 * (g_plus - g_minus) / curvature if curvature > 0.0 else 0.0
    delta = float(np.clip(delta, -0.5, 0.5))
    sigma = sigma_scale * h / np.sqrt(curvature) if curvature > 0.0 else sigma_scale * h  # a flat top: a bin
    shift = (m0 - half + i + delta) * h
    return AxialShift(shift, max(float(sigma), sigma_floor_m), best, ratio)


@dataclass(slots=True)
class _Entry:
    keyframe: int
    distance_m: float
    profile: AxialProfile


class AxialLinker:
    """Recent keyframes' profiles, and the axial-shift factors of each new keyframe against them.

    Parameters
    ----------
    min_baseline_m, max_baseline_m : float
        Travel between the two keyframes of a link (m).  The shortest keeps
        features fixed to the sensor (its scan pattern, the robot's own
        parts) out of the searched window; the longest is kept inside the
        smoother's window by the caller.
    max_links : int
        Links per new keyframe, spread evenly over the matched baselines.
    min_overlap_m : float
        Wall both profiles judged, along the axis at the predicted shift (m).
    match : dict
        Keyword arguments of :func:`match_profiles` (``search_m``, ``min_score``, ...).
    kernel_width : float
        Cauchy width of the factors (σ).
    """

    def __init__(
        self,
        *,
        min_baseline_m: float,
        max_baseline_m: float,
        max_links: int,
        min_overlap_m: float,
        match: dict[str, float],
        kernel_width: float,
    ) -> None:
        self._min_baseline = min_baseline_m
        self._max_baseline = max_baseline_m
        self._max_links = max_links
        self._min_overlap = min_overlap_m
        self._match = match
        self._kernel_width = kernel_width
        self._recent: deque[_Entry] = deque()
        self.matched: list[tuple[int, int, AxialShift]] = []  # (j, k, shift) of every link made
        self.records: list[AxialLinkRecord] = []  # every link's factor, for the batch slip test

    def links(
        self,
        k: int,
        profile: AxialProfile | None,
        distance_m: float,
        T_map_base_k: FloatArray,
        current: gtsam.Values,
    ) -> list[gtsam.CustomFactor]:
        """Axial-shift factors between keyframe ``k`` (at its initial ``T_map_base_k``) and earlier ones.

        ``current`` holds the running estimate of earlier poses; only
        keyframes still in it, between ``min_baseline_m`` and ``max_baseline_m``
        of travel back, are tried.  The profile is then kept for later keyframes.
        """
        while self._recent and self._recent[0].distance_m < distance_m - self._max_baseline:
            self._recent.popleft()
        if profile is None:
            return []
        found: list[tuple[float, int, AxialShift]] = []
        for entry in self._recent:
            baseline = distance_m - entry.distance_m
            if baseline < self._min_baseline or not current.exists(X(entry.keyframe)):
                continue
            T_j = current.atPose3(X(entry.keyframe)).matrix()
            d_j = entry.profile.direction_base
            predicted = float(d_j @ (T_j[:3, :3].T @ (T_map_base_k[:3, 3] - T_j[:3, 3])))
            lo = max(entry.profile.extent_m[0], profile.extent_m[0] + predicted)
            hi = min(entry.profile.extent_m[1], profile.extent_m[1] + predicted)
            if hi - lo < self._min_overlap:
                continue
            shift = match_profiles(entry.profile, profile, predicted, **self._match)
            if shift is not None:
                found.append((baseline, entry.keyframe, shift))
        self._recent.append(_Entry(k, distance_m, profile))
        if not found:
            return []
        found.sort(key=lambda f: f[0])
        pick = np.unique(np.round(np.linspace(0, len(found) - 1, min(self._max_links, len(found)))).astype(int))
        inflation = np.sqrt(len(pick))
        factors = []
        for i in pick:
            _, j, shift = found[i]
            self.matched.append((j, k, shift))
            d_j = next(e.profile.direction_base for e in self._recent if e.keyframe == j)
            sigma = inflation * shift.sigma_m
            factor = make_axial_shift_factor(
                X(j), X(k), d_j, shift.shift_m, sigma, kernel="cauchy", kernel_width=self._kernel_width
            )
            factors.append(factor)
            self.records.append(AxialLinkRecord(j, k, factor, sigma, np.asarray(d_j, dtype=float)))
        return factors


def keyframe_profile(points_base: FloatArray, fit: LocalPipeFit | None, est: EstimatorConfig) -> AxialProfile | None:
    """The axial signature of a LiDAR keyframe's points about its local fit; None without a fit or in a bend.

    ``points_base`` (N, 3) in the keyframe's base frame.  The denser the
    points the fainter the features that stand out: a joint gap's hole and
    pile need the keyframe's points before voxelisation (measured on a short
    sewer mission: 1 cm voxel centroids gave no joint link, the raw points
    110 links with 0.76 mm rms error); voxel centroids still carry the far end
    of the wall band (a pipe end, a deflected joint).  The front end's scan
    thinning (``frontend.lidar.scan_max_points``, 2500 of a MID-70 frame's
    8-9k points) takes the joints away again: the same stretch with 30 % of
    the raw points gave links only where the pipe's end was in view.
    """
    if fit is None or fit.shape in ("bend", "unknown"):
        return None
    return axial_profile(
        points_base, fit.point_base, fit.direction_base, fit.radius_m, bin_m=est.axial_bin_m,
        threshold=est.axial_threshold,
    )


def make_axial_linker(est: EstimatorConfig) -> AxialLinker | None:
    """The linker the ``axial_`` keys of ``estimator`` describe, or None when ``axial_links`` is off.

    The longest baseline is kept within 0.9 of the online window (``online_lag_m``),
    so both poses of a link are still in the running smoother.
    """
    if not est.axial_links:
        return None
    if est.axial_min_baseline_m <= est.axial_search_m:
        raise ConfigError(
            f"estimator.axial_min_baseline_m ({est.axial_min_baseline_m}) must exceed axial_search_m "
            f"({est.axial_search_m}): features fixed to the sensor would match at zero shift"
        )
    return AxialLinker(
        min_baseline_m=est.axial_min_baseline_m,
        max_baseline_m=min(est.axial_max_baseline_m, 0.9 * est.online_lag_m),
        max_links=est.axial_max_links,
        min_overlap_m=est.axial_min_overlap_m,
        match={
            "search_m": est.axial_search_m,
            "min_score": est.axial_min_score,
            "max_ratio": est.axial_max_ratio,
            "exclusion_m": 4.0 * est.axial_bin_m,
            "sigma_scale": est.axial_sigma_scale,
            "sigma_floor_m": est.axial_sigma_floor_m,
        },
        kernel_width=est.axial_kernel_width,
    )
