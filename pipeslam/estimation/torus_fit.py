"""One keyframe's wall points fitted by a torus: the local shape of a bend, in the base frame.

The torus (frame ``T_base_bend``: origin at the centre of curvature, z normal
to the bend plane) has bend radius ``c`` and pipe radius ``r``; a point's
residual is its geometric distance to the surface,
``√((ρ − c)² + z²) − r`` with ``ρ = √(x² + y²)`` in the bend frame
(:mod:`pipeslam.factors.torus`).  The unknowns are the centre (3), the plane
normal (2, a tangent-plane step from the start's), ``c`` and ``r``; a robust
(soft-L1) least-squares fit from a start, or from several: where no earlier
bend gives one, the last straight axis ``(point, direction, radius)`` with the
bend turning towards one of ``_N_CLOCK`` directions around it and a bend radius of
``_RADIUS_STARTS`` pipe radii, the tangent point at the points' nearest axial end;
only the ``_N_REFINED`` starts of least robust cost are optimised (with the
analytic Jacobian of :func:`_jacobian`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

__all__ = ["TorusFit", "fit_torus"]

FloatArray = NDArray[np.float64]

_N_CLOCK = 8
_N_REFINED = 3  # multi-start: the starts of least robust cost that are optimised
_RHO_MIN = 1e-12
_RADIUS_STARTS = (2.0, 4.0, 8.0)
_MAX_RADIUS_REL = 20.0  # a bend radius beyond this many pipe radii (10 D) is a straight pipe within a keyframe
_RADIUS_TOL_REL = 0.02  # a bend keeps the pipe's radius: a fit straying further found another surface


@dataclass(frozen=True, slots=True)
class TorusFit:
    """``T_base_bend`` (4, 4); ``bend_radius_m`` c, ``radius_m`` r; ``sigma0_m`` the robust
    residual scale (1.4826·MAD); ``inliers`` (N,) points within 3 σ0 of the surface;
    ``sagitta_m`` how far the bend's centre circle bows over the arc Δφ the inliers span
    about the bend's normal (1st to 99th percentile), c·(1 − cos(Δφ/2)): how much the
    points show the pipe curving at all (a straight pipe's is 0)."""

    T_base_bend: FloatArray
    bend_radius_m: float
    radius_m: float
    sigma0_m: float
    inliers: NDArray[np.bool_]
    sagitta_m: float


def _frame(centre: FloatArray, normal: FloatArray) -> FloatArray:
    z = normal / np.linalg.norm(normal)
    x = np.cross(z, [1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.cross(z, [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    T[:3, 3] = centre
    return T


def _geometry(
    params: FloatArray, points: FloatArray, n0: FloatArray, e1: FloatArray, e2: FloatArray
) -> tuple[FloatArray, FloatArray, float, FloatArray, FloatArray, FloatArray, FloatArray]:
    """``(v, n, |m|, h, w, ρ, s)`` of the torus ``params`` for ``points`` (see :func:`_jacobian`)."""
    centre, a, b, c = params[:3], params[3], params[4], params[5]
    m = n0 + a * e1 + b * e2
    m_norm = float(np.linalg.norm(m))
    n = m / m_norm
    v = points - centre
    h = v @ n
    w = v - h[:, None] * n
    rho = np.maximum(np.linalg.norm(w, axis=1), _RHO_MIN)
    s = np.maximum(np.sqrt((rho - c) ** 2 + h**2), _RHO_MIN)
    return v, n, m_norm, h, w, rho, s


def _residuals(params: FloatArray, points: FloatArray, n0: FloatArray, e1: FloatArray, e2: FloatArray) -> FloatArray:
    """Distances (N,) of ``points`` to the torus: ``s − r`` (module docstring)."""
    *_, s = _geometry(params, points, n0, e1, e2)
    return s - params[6]


def _jacobian(params: FloatArray, points: FloatArray, n0: FloatArray, e1: FloatArray, e2: FloatArray) -> FloatArray:
    """∂(s − r)/∂params (N, 7) for params ``[centre (3), a, b, c, r]``.

    With the normal ``n = m/|m|``, ``m = n0 + a e1 + b e2``, ``v = p − centre``,
    ``h = v·n``, ``w = v − h n``, ``ρ = |w|``, ``s = √((ρ − c)² + h²)``:
    ``∂s/∂centre = −((ρ − c)/s · w/ρ + h/s · n)`` (the wall normal),
    ``∂s/∂a = (h c / (s ρ)) · (w·e1)/|m|`` (likewise b with e2),
    ``∂s/∂c = −(ρ − c)/s``, ``∂(s − r)/∂r = −1``.
    """
    c = params[5]
    _, n, m_norm, h, w, rho, s = _geometry(params, points, n0, e1, e2)
    d = rho - c
    J = np.empty((len(points), 7))
    J[:, :3] = -((d / (s * rho))[:, None] * w + (h / s)[:, None] * n)
    k = h * c / (s * rho * m_norm)
    J[:, 3] = k * (w @ e1)
    J[:, 4] = k * (w @ e2)
    J[:, 5] = -d / s
    J[:, 6] = -1.0
    return J


def _robust_cost(residuals: FloatArray, scale: float) -> float:
    """scipy's soft-L1 cost ``Σ scale² (√(1 + (e/scale)²) − 1)`` of the residuals (m²)."""
    return float(scale**2 * np.sum(np.sqrt(1.0 + (residuals / scale) ** 2) - 1.0))


def _fit_from(
    points: FloatArray, T_base_bend: FloatArray, c: float, r: float, scale: float, *, fixed_radii: bool = False
) -> tuple[float, TorusFit]:
    """Robust fit from one start ``(T_base_bend, c, r)``: its soft-L1 cost and the fit.

    ``fixed_radii`` keeps ``c`` and ``r`` and fits only the centre and the normal.
    """
    n0 = T_base_bend[:3, 2]
    e1, e2 = T_base_bend[:3, 0], T_base_bend[:3, 1]
    x0 = np.r_[T_base_bend[:3, 3], 0.0, 0.0, c, r]
    n_free = 5 if fixed_radii else 7

    def residuals(x: FloatArray) -> FloatArray:
        return _residuals(np.r_[x, x0[n_free:]], points, n0, e1, e2)

    def jacobian(x: FloatArray) -> FloatArray:
        return _jacobian(np.r_[x, x0[n_free:]], points, n0, e1, e2)[:, :n_free]

    sol = least_squares(residuals, x0[:n_free], jac=jacobian, loss="soft_l1", f_scale=scale, max_nfev=200)
    x = np.r_[sol.x, x0[n_free:]]
    n = n0 + x[3] * e1 + x[4] * e2
    res = residuals(sol.x)
    sigma0 = float(1.4826 * np.median(np.abs(res - np.median(res))))
    T = _frame(x[:3], n)
    inliers = np.abs(res) <= 3.0 * max(sigma0, 1e-9)
    fit = TorusFit(T, float(x[5]), float(x[6]), sigma0, inliers, _sagitta(points[inliers], T, float(x[5])))
    return float(sol.cost), fit


def _sagitta(points: FloatArray, T_base_bend: FloatArray, c: float) -> float:
    """c·(1 − cos(Δφ/2)), Δφ the 1st-99th percentile arc of ``points`` about the bend's normal."""
    if len(points) < 2:
        return 0.0
    local = (points - T_base_bend[:3, 3]) @ T_base_bend[:3, :3]
    phi = np.arctan2(local[:, 1], local[:, 0])
    mean = np.arctan2(np.sin(phi).mean(), np.cos(phi).mean())
    lo, hi = np.percentile(np.angle(np.exp(1j * (phi - mean))), [1.0, 99.0])
    return c * (1.0 - np.cos(0.5 * (hi - lo)))


def _starts(points: FloatArray, point: FloatArray, direction: FloatArray, radius: float) -> list[tuple[FloatArray, float]]:
    d = direction / np.linalg.norm(direction)
    e1 = np.cross(d, [0.0, 0.0, 1.0]) if abs(d[2]) < 0.9 else np.cross(d, [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(d, e1)
    s0 = float(np.min((points - point) @ d))
    out = []
    for beta in np.arange(_N_CLOCK) * 2.0 * np.pi / _N_CLOCK:
        toward = np.cos(beta) * e1 + np.sin(beta) * e2
        for k in _RADIUS_STARTS:
            c = k * radius
            out.append((_frame(point + s0 * d + c * toward, np.cross(d, toward)), c))
    return out


def fit_torus(
    points: FloatArray,
    sigmas: FloatArray,
    *,
    start: tuple[FloatArray, float, float] | None = None,
    axis: tuple[FloatArray, FloatArray, float] | None = None,
) -> TorusFit | None:
    """Torus through ``points`` (N, 3) base frame; None when no start converges to a bend.

    A fit counts as a bend when its pipe radius is within ``_RADIUS_TOL_REL`` of the
    start's (the bend so far, the straight axis, or the points' median distance from
    base x) and its bend radius between the pipe radius and ``_MAX_RADIUS_REL`` of it.

    Parameters
    ----------
    points, sigmas : the keyframe's wall points and their wall-normal sigmas (m).
    start : ``(T_base_bend, c, r)`` of the bend so far (one start, its radii kept: a ring
        reaching past the bend's end onto the straight tangent then misfits instead of
        stretching ``c``), or None.
    axis : ``(point, direction, radius)`` of the last straight axis in the base frame,
        for the multi-start when there is no ``start`` (base x through the origin
        with the points' median distance from it otherwise).
    """
    pts = np.asarray(points, dtype=float)
    scale = 3.0 * float(np.median(sigmas))
    if start is not None:
        candidates = [(start[0], start[1])]
        r0 = start[2]
    else:
        if axis is None:
            r0 = float(np.median(np.hypot(pts[:, 1], pts[:, 2])))
            axis = (np.zeros(3), np.array([1.0, 0.0, 0.0]), r0)
        r0 = axis[2]
        candidates = _starts(pts, axis[0], axis[1], r0)
        screen = [_robust_cost(_residuals(np.r_[T[:3, 3], 0.0, 0.0, c, r0], pts, T[:3, 2], T[:3, 0], T[:3, 1]), scale)
                  for T, c in candidates]
        candidates = [candidates[i] for i in np.argsort(screen)[:_N_REFINED]]
    best: tuple[float, TorusFit] | None = None
    for T, c in candidates:
        try:
            cost, fit = _fit_from(pts, T, c, r0, scale, fixed_radii=start is not None)
        except (ValueError, np.linalg.LinAlgError):
            continue
        if abs(fit.radius_m - r0) > _RADIUS_TOL_REL * r0:
            continue
        if not fit.radius_m < fit.bend_radius_m < _MAX_RADIUS_REL * fit.radius_m:
            continue
        if best is None or cost < best[0]:
            best = (cost, fit)
    return None if best is None else best[1]
