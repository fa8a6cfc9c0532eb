"""The peak height of a smooth dome of wall points (a dent's depth), from the points themselves.

A dent's depth is the wall's largest deviation from the clean reference.  The
cells of the unrolled wall (2 cm × 5°) average the dome over their area, and
a dome whose crest falls on a cell corner loses up to a tenth of its height
there (a raised-cosine dent 15 cm long, 40° wide: −1.5 mm of 15 mm); the
deepest single point is biased the other way by the point noise.  So the
height is taken from a quadric fitted (least absolute deviations, so a
misregistered view's shallow points do not pull it) to the points near the crest, with x
along the axis and y around the clock on the unrolled wall (any linear units:
the crest's height does not depend on them)::

    z = c₀ + c₁x + c₂y + c₃x² + c₄y² + c₅xy,    peak = c₀ + ½ [c₁ c₂] · (x*, y*)

with (x*, y*) = −H⁻¹[c₁ c₂] the crest, H the quadric's Hessian (which must be
negative definite).  The fit starts on the points handed in (the component's
half-maximum region of the smoothed grid), then keeps, ``iterations`` times,
the points where the fitted quadric is at least ``level`` × its peak (a
region chosen by the model, not by the points' own noisy values, so the
selection adds no bias) and rejects residuals beyond 3 robust σ.  Over the
top 40 % (``level`` 0.6) the quadric reads a raised-cosine dome ~1 % and a
Gaussian one ~3 % shallow (the quartic term it leaves out).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["dome_peak", "quadric_crest", "quadric_design"]

FloatArray = NDArray[np.floating[Any]]

_MAD = 1.4826
_LAD_ITERATIONS = 15


def quadric_design(x: FloatArray, y: FloatArray) -> FloatArray:
    """Columns ``[1, x, y, x², y², xy]`` (N, 6) of the quadric ``z = c₀ + c₁x + … + c₅xy``."""
    return np.stack([np.ones_like(x), x, y, x * x, y * y, x * y], axis=1)


def _fit(x: FloatArray, y: FloatArray, z: FloatArray) -> FloatArray:
    """Least-absolute-deviation quadric (iteratively reweighted least squares, weights 1/|r|)."""
    A = quadric_design(x, y)
    c, *_ = np.linalg.lstsq(A, z, rcond=None)
    floor = max(1e-3 * float(np.std(z)), 1e-9)
    for _ in range(_LAD_ITERATIONS):
        w = 1.0 / np.sqrt(np.maximum(np.abs(z - A @ c), floor))
        c, *_ = np.linalg.lstsq(A * w[:, None], z * w, rcond=None)
    return c


def _evaluate(c: FloatArray, x: FloatArray, y: FloatArray) -> FloatArray:
    return c[0] + c[1] * x + c[2] * y + c[3] * x * x + c[4] * y * y + c[5] * x * y


def quadric_crest(c: FloatArray) -> tuple[float, float, float] | None:
    """(peak, x*, y*) of a concave quadric, None if it has no maximum."""
    H = np.array([[2 * c[3], c[5]], [c[5], 2 * c[4]]])
    if H[0, 0] >= 0 or np.linalg.det(H) <= 0:
        return None
    xy = np.linalg.solve(H, -c[1:3])
    return float(c[0] + 0.5 * c[1:3] @ xy), float(xy[0]), float(xy[1])


def dome_peak(
    x_m: FloatArray,
    y_m: FloatArray,
    z_m: FloatArray,
    *,
    level: float = 0.6,
    iterations: int = 1,
    min_points: int = 12,
) -> tuple[float, float, float]:
    """Peak height (m) and crest position (x*, y*) (units of x, y) of the dome of points (see module docstring).

    ``x_m``, ``y_m`` (N,) are the points' positions on the unrolled wall
    (along the axis and around the clock, e.g. in grid cells) and ``z_m`` (N,) their
    deviations (+ into the pipe), all near one crest.  NaN (all three) when
    fewer than ``min_points`` points remain, the quadric has no maximum or
    its crest lies outside the points' extent.
    """
    nan = (float("nan"),) * 3
    x, y, z = (np.asarray(v, dtype=float) for v in (x_m, y_m, z_m))
    use = np.isfinite(z)
    if np.count_nonzero(use) < min_points:
        return nan
    lo = np.array([x[use].min(), y[use].min()])
    hi = np.array([x[use].max(), y[use].max()])
    crest = nan
    for _ in range(iterations + 1):
        if np.count_nonzero(use) < min_points:
            return nan
        c = _fit(x[use], y[use], z[use])
        r = z - _evaluate(c, x, y)
        scale = _MAD * float(np.median(np.abs(r[use] - np.median(r[use]))))
        inlier = np.abs(r) <= 3.0 * scale if scale > 0 else np.ones_like(use)
        if np.count_nonzero(use & inlier) < min_points:
            return nan
        c = _fit(x[use & inlier], y[use & inlier], z[use & inlier])
        found = quadric_crest(c)
        if found is None:
            return nan
        crest = found
        # the next fit's region: where this fit draws the crest (not the points' noisy values)
        use = np.isfinite(z) & inlier & (_evaluate(c, x, y) >= level * crest[0])
    peak, xs, ys = crest
    if not (lo[0] <= xs <= hi[0] and lo[1] <= ys <= hi[1]):
        return nan
    return peak, xs, ys
