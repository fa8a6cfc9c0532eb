"""Bend landmarks of the ring graph: keyframes inside a bend tied to one torus.

Where a keyframe's wall is not a straight cylinder (its axis fit misfits),
its points are fitted by a torus (:func:`pipeslam.estimation.torus_fit.fit_torus`).
An accepted fit adds a torus factor (:mod:`pipeslam.factors.torus`) from the
keyframe's pose ``X(k)`` to the current bend's ``B(j)``, ``Q(j)``; consecutive
bend keyframes (at most ``_MAX_GAP`` keyframes apart) share one bend, which
starts at the first fit (its frame in the map ``T_map_base · T_base_bend``,
the rotation about its normal fixed by a gauge prior).  A keyframe joining a
bend is fitted with the bend's radii kept; one that this torus does not
describe (its ring reaching past the bend's end) adds nothing, and no new
bend starts within ``_MAX_GAP`` keyframes of the last one.  A bend starts only
where its first keyframe shows the pipe curving: the torus's centre circle must
bow by at least ``_MIN_SAGITTA_SIGMAS`` point sigmas over the keyframe's arc
(its sagitta).  A keyframe that misfits a cylinder for another reason (a joint
gap, debris) can fit a nearly straight torus: on a straight 200 mm pipe a joint
at 41.7 m gave c = 1.84 m over a 44 mm arc, a sagitta of 0.13 mm against
0.44 mm of point noise, and that lone landmark's curvature and plane, which no
further keyframe observed, made the online smoother's system indeterminate once
the keyframe left its window (pirate's elbow: 15–30 mm, 50–100 σ).

A point's noise in the fit is ``σ'ᵢ = √(σᵢ² + σ_j²)``: its wall-normal σᵢ and
the keyframe's frame misregistration σ_j (``estimator.keyframe_jitter_m``,
vibration the dead reckoning that placed the frames does not see; in a bend it
is no longer hidden along a straight axis).  A fit is accepted when its robust
residual scale σ0 is at most ``bend_max_misfit`` times the median σ'ᵢ.  Each
keyframe then contributes at most ``bend_max_points`` of its fitted wall
points (an even subsample of the inliers), each with sigma
``bend_sigma_scale · max(σ'ᵢ, σ0)``, so a torus that describes the wall less
well than the point noise weighs less.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import gtsam
import numpy as np
from numpy.typing import NDArray

from pipeslam.estimation.torus_fit import fit_torus
from pipeslam.factors.keys import B, Q, X
from pipeslam.factors.torus import make_bend_gauge_factor, make_torus_factor
from pipeslam.geometry import invert

__all__ = ["BendTracker"]

log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]

_MAX_GAP = 3
_FIT_POINTS = 600
_GAUGE_SIGMA_RAD = 0.1
_MIN_SAGITTA_SIGMAS = 3.0  # a new bend's first keyframe must show the pipe curving by this many σ


@dataclass(slots=True)
class _Bend:
    index: int
    last_keyframe: int


class BendTracker:
    """Turns the misfit keyframes of bends into torus factors (module docstring).

    ``max_points`` per keyframe factor, ``sigma_scale`` on the point sigmas,
    ``max_misfit`` the accepted σ0 in point sigmas, ``jitter_m`` σ_j (m).
    """

    def __init__(self, max_points: int, sigma_scale: float, max_misfit: float, jitter_m: float):
        self.max_points = max_points
        self.jitter_m = jitter_m
        self.sigma_scale = sigma_scale
        self.max_misfit = max_misfit
        self._bend: _Bend | None = None
        self.n_bends = 0

    def add(
        self,
        factors: gtsam.NonlinearFactorGraph,
        values: gtsam.Values,
        stamps: dict[int, float],
        current: gtsam.Values,
        k: int,
        T_map_base: FloatArray,
        points: FloatArray,
        sigmas: FloatArray,
        distance_m: float,
        axis: tuple[FloatArray, FloatArray, float] | None,
    ) -> bool:
        """Fit keyframe k's wall points by a torus and add its factor; whether it was added.

        ``T_map_base`` is the keyframe's starting estimate; ``axis`` the last straight
        axis (point, direction, radius) in this keyframe's base frame, or None.
        """
        step = -(-len(points) // _FIT_POINTS)
        sub = points[::step]
        sub_sigma = np.sqrt(sigmas[::step] ** 2 + self.jitter_m**2)  # the frames' misregistration
        bend = self._bend
        start = None
        if bend is not None and k - bend.last_keyframe <= _MAX_GAP and current.exists(B(bend.index)):
            T_base_bend = invert(T_map_base) @ current.atPose3(B(bend.index)).matrix()
            c, r = (float(v) for v in current.atVector(Q(bend.index)))
            start = (T_base_bend, c, r)
        else:
            bend = None
        noise = float(np.median(sub_sigma))
        fit = fit_torus(sub, sub_sigma, start=start, axis=axis)
        # a keyframe near the bend that its torus does not describe sees the bend's end and the
        # straight beyond it: a fresh torus through both surfaces would be a stretched one
        if fit is None or fit.sigma0_m > self.max_misfit * noise:
            log.debug("keyframe %d: no torus factor (misfit %s of the point noise)", k,
                      "-" if fit is None else f"{fit.sigma0_m / noise:.1f}")
            return False
        log.debug("keyframe %d at %.3f m: torus c %.1f mm r %.2f mm, misfit %.2f, sagitta %.2f", k,
                  distance_m, 1e3 * fit.bend_radius_m, 1e3 * fit.radius_m, fit.sigma0_m / noise,
                  fit.sagitta_m / noise)
        if bend is None and fit.sagitta_m < _MIN_SAGITTA_SIGMAS * noise:
            log.debug("keyframe %d: no bend (the torus bows %.2f of the point noise)", k,
                      fit.sagitta_m / noise)
            return False
        if bend is None:
            bend = _Bend(self.n_bends, k)
            self.n_bends += 1
            T_map_bend = gtsam.Pose3(T_map_base @ fit.T_base_bend)
            values.insert(B(bend.index), T_map_bend)
            values.insert(Q(bend.index), np.array([fit.bend_radius_m, fit.radius_m]))
            factors.add(make_bend_gauge_factor(B(bend.index), T_map_bend, _GAUGE_SIGMA_RAD))
        bend.last_keyframe = k
        self._bend = bend
        inl = fit.inliers
        take = np.flatnonzero(inl)[:: -(-int(inl.sum()) // self.max_points)]
        sigma = self.sigma_scale * np.maximum(sub_sigma[take], fit.sigma0_m)
        factors.add(make_torus_factor(X(k), B(bend.index), Q(bend.index), sub[take], sigma))
        stamps[B(bend.index)] = distance_m
        stamps[Q(bend.index)] = distance_m
        return True

