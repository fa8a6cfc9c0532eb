"""Which of a keyframe's wall points fit its local axis: the window ahead, cut short at a kink.

A LiDAR keyframe's axis factor fits one straight cylinder to the wall points
``lo ≤ x ≤ hi`` ahead of the base (``estimator.axis_window_m``, base frame).
Where that window reaches past a deflected joint (or into a bend) the wall is
two cylinders, and the single fit leans toward the far one: a 2° joint 1.3 m
ahead turned the fitted axis by 0.2–2.0° in the base frame over the 0.9 m
before the base reached it, the misfit test did not see it (2 cm range noise),
and those biased fits, entered as axis factors, turned the map's yaw by 1°
(demo-50: cross-track 3.7 mm aligned against dead reckoning's 1.2 mm).

The check splits the window at its middle ``m = (lo + hi)/2`` and fits the
near part (``x ≤ m``) and the far part (``x > m``) apart.  Their directions
``d_n, d_f`` (independent points, so independent errors) agree when

    ∠(d_n, d_f) ≤ n_sigma · √(σ_n² + σ_f²),    σ² = ½(C_φφ + C_θθ) + σ_floor²,

with ``C`` each fit's own covariance of its two direction angles.  When they
do not, the wall bends inside the window and only the near part is used: the
part nearer the base, whose axis is the one the base is in.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from pipeslam.cylinder import CylinderFit, fit_cylinder
from pipeslam.errors import PipeslamError

__all__ = ["straight_window"]

FloatArray = NDArray[np.float64]


def _direction_sigma(fit: CylinderFit) -> float:
    """RMS 1σ (rad) of the fit's two direction angles ``φ, θ`` (covariance indices 3, 4)."""
    return float(np.sqrt(0.5 * (fit.covariance[3, 3] + fit.covariance[4, 4])))


def straight_window(
    wall_base: FloatArray,
    sigma_m: FloatArray,
    window_m: tuple[float, float],
    *,
    min_points: int,
    floor_rad: float,
    n_sigma: float = 3.0,
    max_points: int = 2000,
    init: CylinderFit | None = None,
) -> NDArray[np.bool_]:
    """The mask (N,) of ``wall_base`` (N, 3) points, base frame, that fit the keyframe's axis.

    The window ``lo ≤ x ≤ hi`` (m, base x) of ``window_m``, or its near half
    when the two halves' axes disagree (module docstring).  ``sigma_m`` (N,)
    are the points' radial σ; each half is fitted on at most ``max_points``
    evenly picked points, and a half with fewer than ``min_points`` points, or
    whose fit fails, leaves the whole window.  ``floor_rad`` is added in
    quadrature to each half's direction σ.
    """
    lo, hi = window_m
    x = np.asarray(wall_base, dtype=float)[:, 0]
    window = (x >= lo) & (x <= hi)
    middle = 0.5 * (lo + hi)
    halves = [np.flatnonzero(window & (x <= middle)), np.flatnonzero(window & (x > middle))]
    if min(len(h) for h in halves) < min_points:
        return window
    fits = []
    for idx in halves:
        pick = idx[:: max(1, len(idx) // max_points)]
        try:
            fits.append(fit_cylinder(wall_base[pick], sigmas=sigma_m[pick], init=init))
        except PipeslamError:
            return window
    near, far = fits
    angle = float(np.arccos(min(abs(float(near.direction @ far.direction)), 1.0)))
    sigma = np.sqrt(_direction_sigma(near) ** 2 + _direction_sigma(far) ** 2 + 2.0 * floor_rad**2)
    if angle <= n_sigma * sigma:
        return window
    return window & (x <= middle)
