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
do not, the wall bends inside the window.  The kink is then placed at the
split ``c`` (the middle or ``lo + (hi − lo)·i/8``, i = 1…7) whose two sides
disagree by the most sigmas, and the longer side of it is kept: ``x ≤ c``
when ``c`` is at or past the middle, else ``x > c``.  Cutting at the middle
alone kept a near half that itself crossed the kink when the joint was less
than half a window ahead (sewer-60: fits 0.3–0.6° off the true axis
0.4–0.75 m before each deflected joint).  The far side is a valid
measurement too: the base sees the next pipe's axis line, and the piece
tracker gives that fit to the next piece.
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

    The window ``lo ≤ x ≤ hi`` (m, base x) of ``window_m``, or its longer side
    of the kink when the two halves' axes disagree (module docstring).  ``sigma_m`` (N,)
    are the points' radial σ; each half is fitted on at most ``max_points``
    evenly picked points, and a half with fewer than ``min_points`` points, or
    whose fit fails, leaves the whole window.  ``floor_rad`` is added in
    quadrature to each half's direction σ.
    """
    lo, hi = window_m
    x = np.asarray(wall_base, dtype=float)[:, 0]
    window = (x >= lo) & (x <= hi)
    middle = 0.5 * (lo + hi)
    split = _split(wall_base, sigma_m, window, x, middle, min_points, floor_rad, max_points, init)
    if split is None or split[0] <= n_sigma * split[1]:
        return window
    best, z = middle, split[0] / split[1]
    for i in (1, 2, 3, 5, 6, 7):  # the kink: the split whose sides disagree by the most sigmas
        c = lo + (hi - lo) * i / 8.0
        other = _split(wall_base, sigma_m, window, x, c, min_points, floor_rad, max_points, init)
        if other is not None and other[0] / other[1] > z:
            best, z = c, other[0] / other[1]
    return window & (x <= best) if best >= middle else window & (x > best)


def _split(
    wall_base: FloatArray,
    sigma_m: FloatArray,
    window: NDArray[np.bool_],
    x: FloatArray,
    c: float,
    min_points: int,
    floor_rad: float,
    max_points: int,
    init: CylinderFit | None,
) -> tuple[float, float] | None:
    """Angle (rad) between the axes fitted to the window's points ``x ≤ c`` and ``x > c``, and its σ.

    None when a side has fewer than ``min_points`` points or its fit fails.
    """
    fits = []
    for idx in (np.flatnonzero(window & (x <= c)), np.flatnonzero(window & (x > c))):
        if len(idx) < min_points:
            return None
        pick = idx[:: max(1, len(idx) // max_points)]
        try:
            fits.append(fit_cylinder(wall_base[pick], sigmas=sigma_m[pick], init=init))
        except PipeslamError:
            return None
    near, far = fits
    angle = float(np.arccos(min(abs(float(near.direction @ far.direction)), 1.0)))
    sigma = float(np.sqrt(_direction_sigma(near) ** 2 + _direction_sigma(far) ** 2 + 2.0 * floor_rad**2))
    return angle, sigma
