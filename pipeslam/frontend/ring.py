"""The laser-ring front end: one :class:`~pipeslam.types.RingFrame` in, one measurement out.

Per frame (:meth:`RingFrontend.process`), a recipe:

1. skip frames without laser (all radii NaN) or with fewer than
   ``frontend.ring.min_valid_points`` triangulated points, counting them;
2. centre-correct and triangulate the radii with their r_c-noise covariances
   (:mod:`pipeslam.frontend.ring_triangulation`);
3. robust frame fit: RANSAC circle in the y–z plane (band: the wall band
   floor or k σ of the points' noise), then the cylinder fit on its inliers
   (:mod:`pipeslam.frontend.ring_fit`);
4. in ring order (by image angle), flag outward segments (reflections,
   rejected) and inward stretches (obstacles, kept) against that fit and the
   previous frames' fits (:mod:`pipeslam.frontend.ring_reflections`);
5. refit the cylinder on the remaining wall points, with the tilt prior
   taken from the mounting (the pipe axis ≈ the base x axis).

The estimator takes the fast path, :meth:`RingFrontend.process_batch`: the
same recipe for a keyframe's stack of frames at once, vectorised over frames
× angles, without the per-frame fit covariance
(:mod:`pipeslam.frontend.ring_batch`; ~0.3 ms of CPU per 360-angle frame on
pirate against ~6 ms frame by frame).

Everything stays in the **ring** frame; ``T_base_ring`` (the configured
``ring.extrinsic``) takes it to the base frame.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pipeslam.config import PipeslamConfig
from pipeslam.errors import ConfigError, EstimationError
from pipeslam.frontend.ring_batch import RingBatch, process_frames
from pipeslam.frontend.ring_circle import robust_circle
from pipeslam.frontend.ring_fit import RingFit, fit_ring, radial_residuals
from pipeslam.frontend.ring_reflections import deviation_threshold, reject_reflections
from pipeslam.frontend.ring_triangulation import (
    RingCalibration,
    centre_correct,
    triangulate,
    triangulate_with_covariance,
)
from pipeslam.types import RingFrame

__all__ = [
    "RingBatch",
    "RingCalibration",
    "RingFit",
    "RingFrontend",
    "RingMeasurement",
    "fit_ring",
    "reject_reflections",
    "triangulate",
    "triangulate_with_covariance",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True, slots=True)
class RingMeasurement:
    """The triangulated ring of one frame, in the ring frame.

    ``points_ring`` (N, 3) m, the frame's valid points in ring order;
    ``point_cov`` (N, 3, 3) m² (rank 1, from σ_rc); ``angles_rad`` (N,)
    centre-corrected image angles; ``wall_mask`` (N,) points used in the pipe
    fit; ``reflection_mask`` (N,) rejected outward stretches (not wall, not
    to be mapped); ``inward_mask`` (N,) inward stretches (obstacles, deposits:
    kept for the anomaly stage, not wall); ``residual_m`` (N,) signed distance
    from the fitted wall, + outward (NaN without a fit); ``fit`` the per-frame
    pipe fit or None when it failed.
    """

    t_ns: int
    points_ring: FloatArray
    point_cov: FloatArray
    angles_rad: FloatArray
    wall_mask: BoolArray
    reflection_mask: BoolArray
    inward_mask: BoolArray
    residual_m: FloatArray
    fit: RingFit | None

    @property
    def points_kept(self) -> FloatArray:
        """(M, 3) the points without the rejected reflections."""
        return self.points_ring[~self.reflection_mask]


def tilt_prior_from_mounting(T_base_ring: FloatArray) -> FloatArray:
    """(τ_y, τ_z) of the base x axis seen in the ring frame: the prior mean of the pipe axis tilt.

    The base x axis in ring coordinates is ``d = R_base_ringᵀ·e_x`` (sign
    flipped to d_x > 0); τ_y = atan(d_y/d_x), τ_z = atan(d_z/d_x).
    Raises :class:`ConfigError` when the ring axis is (nearly) perpendicular to base x.
    """
    d = np.asarray(T_base_ring, dtype=float)[:3, :3].T @ np.array([1.0, 0.0, 0.0])
    if abs(d[0]) < np.cos(np.radians(80.0)):
        raise ConfigError(
            "ring.extrinsic: the ring sensor's x axis must look along base x (within 80°)"
        )
    d = d if d[0] > 0 else -d
    return np.arctan2(d[1:], d[0])


class RingFrontend:
    """Streaming laser-ring front end (module docstring has the recipe).

    Raises :class:`ConfigError` naming the missing ``ring.*`` calibration key.
    """

    def __init__(self, config: PipeslamConfig) -> None:
        self.calib = RingCalibration.from_config(config.ring)
        self.settings = config.frontend.ring
        self.T_base_ring = config.ring.extrinsic.T_base_sensor
        self._tilt_prior = tilt_prior_from_mounting(self.T_base_ring)
        self._tilt_sigma = float(np.radians(self.settings.tilt_prior_sigma_deg))
        self._history: deque[RingFit] = deque(maxlen=max(self.settings.history_frames, 1))
        self._batch_history = np.zeros((0, 5))
        self._rng = np.random.default_rng(0)
        self.counts: dict[str, int] = dict.fromkeys(
            (
                "frames",
                "skipped_no_laser",
                "skipped_few_points",
                "points_valid",
                "points_invalid",
                "points_reflection",
                "points_inward",
                "fits",
                "fits_failed",
            ),
            0,
        )

    def _fit(self, points: FloatArray, init: RingFit | None, multistart: bool) -> RingFit:
        return fit_ring(
            points,
            tilt_prior_rad=self._tilt_prior,
            tilt_prior_sigma_rad=self._tilt_sigma,
            init=init,
            fit_ovality=self.settings.fit_ovality,
            multistart=multistart,
            max_iterations=self.settings.fit_max_iterations,
        )

    def process_batch(self, frames: list[RingFrame]) -> RingBatch:
        """Process a stack of frames at once (:mod:`pipeslam.frontend.ring_batch`), counting them.

        The fast path of a keyframe: masks and point noise, no per-frame fit
        covariance.  Its reflection history is its own (the frames of earlier
        calls to this method), separate from :meth:`process`'s.
        """
        batch, self._batch_history, counts = process_frames(
            frames, self.calib, self.settings, self._tilt_prior, self._batch_history, self._rng
        )
        for key, value in counts.items():
            self.counts[key] += value
        return batch

    def process(self, frame: RingFrame) -> RingMeasurement | None:
        """Triangulate, clean and fit one frame; None for a skipped frame (counted)."""
        s, c = self.settings, self.counts
        c["frames"] += 1
        finite = np.isfinite(frame.radii_px)
        if not finite.any():
            c["skipped_no_laser"] += 1
            return None
        points, cov, valid = triangulate_with_covariance(
            frame.radii_px, frame.angles_rad, self.calib, s.sigma_rc_px
        )
        c["points_invalid"] += int((finite & ~valid).sum())
        n = int(valid.sum())
        if n < s.min_valid_points:
            c["skipped_few_points"] += 1
            return None
        c["points_valid"] += n
        points, cov = points[valid], cov[valid]
        angles = centre_correct(frame.radii_px, frame.angles_rad, self.calib.center_px)[1][valid]
        none = np.zeros(n, dtype=bool)
        try:
            # the RANSAC band: the wall band floor, or k σ of the points' radial noise
            sigma_radial = float(np.median(np.sqrt(cov[:, 1, 1] + cov[:, 2, 2])))
            band = max(s.deviation_min_m, s.deviation_sigma * sigma_radial)
            _, _, inliers = robust_circle(points[:, 1:], band_m=band)
            previous = self._history[-1] if self._history else None
            rough = self._fit(points[inliers], previous, multistart=previous is None)
            e = radial_residuals(rough, points)
            t = deviation_threshold(e, s.deviation_sigma, s.deviation_min_m)
            history = (
                np.stack([radial_residuals(f, points) for f in self._history])
                if self._history and s.history_frames > 0
                else None
            )
            order = np.argsort(angles, kind="stable")  # ring order around the image
            reflection, inward = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
            reflection[order], inward[order] = reject_reflections(
                e[order], t, history_residual_m=None if history is None else history[:, order]
            )
            wall = ~(reflection | inward)
            fit = self._fit(points[wall], rough, multistart=True)
        except EstimationError:
            c["fits_failed"] += 1
            nan = np.full(n, np.nan)
            return RingMeasurement(frame.t_ns, points, cov, angles, none, none, none, nan, None)
        c["fits"] += 1
        c["points_reflection"] += int(reflection.sum())
        c["points_inward"] += int(inward.sum())
        self._history.append(fit)
        return RingMeasurement(
            frame.t_ns,
            points,
            cov,
            angles,
            wall,
            reflection,
            inward,
            radial_residuals(fit, points),
            fit,
        )
