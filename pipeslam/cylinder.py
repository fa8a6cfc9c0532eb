"""Cylinder fits: the LiDAR paper's Levenberg–Marquardt fit and a robust weighted variant.

Model
-----
A cylinder is an axis line through ``P₀`` with unit direction ``d`` and a
radius ``R``.  The residual of a point ``Pᵢ`` is its signed distance from the
surface (metres, positive outside)::

    eᵢ = ‖(Pᵢ − P₀) × d‖ − R

Parametrisation
---------------
Every fit is expressed in a *fit frame* ``T_world_fit`` (4×4) with five
parameters ``x = [Y0, Z0, R, φ, θ]``::

    P₀ = T_world_fit · (0, Y0, Z0)
    d  = R_world_fit · (cos φ cos θ, sin φ cos θ, sin θ)

The paper's fit (:func:`fit_cylinder_paper`) uses the world axes with the
origin moved to ``x = x̄`` (the mean x of the points): the axis point's X is
fixed, as in the paper, whose pipe ran along x (for an initial axis nearer y
or z the axes are cycled so that the fixed one is nearest the axis).  It is
singular for an axis perpendicular to the fixed one.  The robust fit (:func:`fit_cylinder`) re-centres the frame at every
iteration on the current axis point with its x axis along the current axis,
so the parameters start at ``(0, 0, R, 0, 0)`` for any axis direction and the
singularity ``θ = ±90°`` is never approached.  The covariance of a result is
the 5×5 covariance of ``x`` in the result's own ``T_world_fit``; for the robust
fit that frame has its origin at the reported axis point and columns
``[d, e₁, e₂]``, so ``covariance[:2, :2]`` is the axis position's covariance
across the axis at the point nearest the inliers' centroid.

Precision
---------
With normalised weights ``wᵢ`` (mean 1; ``wᵢ ∝ 1/σᵢ²`` given per-point radial
noise ``σᵢ``), ``σ0 = sqrt(Σ wᵢeᵢ² / (n − 5))`` and the covariance is
``σ0² (JᵀWJ)⁻¹`` at the solution; the diameter's 2σ precision is ``4 σ_R``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares

from pipeslam.cylinder_ransac import estimate_normals, ransac_cylinder
from pipeslam.errors import EstimationError, InputError

__all__ = [
    "CylinderFit",
    "CylinderInit",
    "axis_frame",
    "cylinder_residuals",
    "fit_cylinder",
    "fit_cylinder_paper",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

_GATE_K = 3.0  # inlier gate: |e/σᵢ| < k · robust scale
_MAX_GATE_ROUNDS = 30
_SETTLE_POINTS = 1500  # larger fits settle their gate on this many points before all
_SETTLED_FRACTION = 1e-3  # the gate has settled when it changes fewer inliers than this
_MAD_TO_SIGMA = 1.4826


@dataclass(frozen=True)
class CylinderFit:
    """A fitted cylinder with its precision.

    Attributes
    ----------
    point : ndarray, shape (3,)
        Axis point nearest the centroid of the inliers (world frame of the points), m.
    direction : ndarray, shape (3,)
        Unit axis direction.
    radius_m : float
        Radius R.
    covariance : ndarray, shape (5, 5)
        Covariance of ``[Y0, Z0, R, φ, θ]`` in ``T_world_fit`` (m², rad²).
    radius_sigma_m : float
        1σ of the radius (the diameter's σ is twice this).
    sigma0_m : float
        ``sqrt(Σ wᵢeᵢ² / (n − 5))`` over the inliers (weights of mean 1).
    rmse_m : float
        ``sqrt(Σ eᵢ² / n)`` over the inliers (unweighted).
    inliers : ndarray of bool, shape (N,)
        Points used in the final solve.
    n_iterations : int
        Levenberg–Marquardt iterations (Jacobian evaluations) in total.
    converged : bool
        Whether the last solve met its tolerance (and the inlier set settled).
    T_world_fit : ndarray, shape (4, 4)
        The frame of the parametrisation of ``covariance`` (see the module notes).
    """

    point: FloatArray
    direction: FloatArray
    radius_m: float
    covariance: FloatArray
    radius_sigma_m: float
    sigma0_m: float
    rmse_m: float
    inliers: BoolArray
    n_iterations: int
    converged: bool
    T_world_fit: FloatArray

    @property
    def diameter_m(self) -> float:
        """Diameter ``2R`` (m)."""
        return 2.0 * self.radius_m

    @property
    def diameter_precision_2sigma_m(self) -> float:
        """Two standard deviations of the diameter, ``4 σ_R`` (m)."""
        return 4.0 * self.radius_sigma_m


CylinderInit = CylinderFit | tuple[ArrayLike, ArrayLike, float]
"""A start for a fit: a previous fit or ``(axis point, direction, radius)``."""


def cylinder_residuals(
    points: ArrayLike, point: ArrayLike, direction: ArrayLike, radius: float
) -> FloatArray:
    """Signed distances ``‖(Pᵢ − P₀) × d‖ − R`` of points (N, 3) from a cylinder, m (N,)."""
    p = np.asarray(points, dtype=float)
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d)
    v = p - np.asarray(point, dtype=float)
    along = v @ d  # ‖v × d‖² = ‖v‖² − (v·d)² for a unit d
    squared = np.einsum("ij,ij->i", v, v) - along * along
    return np.sqrt(np.maximum(squared, 0.0)) - float(radius)


def _cross3(a: FloatArray, b: FloatArray) -> FloatArray:
    """``a × b`` of two 3-vectors (``np.cross`` spends most of its time on argument checks here)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def axis_frame(point: ArrayLike, direction: ArrayLike) -> FloatArray:
    """``T_world_fit`` (4×4) with origin ``point`` and columns ``[d, e₁, e₂]`` (right-handed)."""
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d)
    helper = np.eye(3)[int(np.argmin(np.abs(d)))]
    e1 = _cross3(d, helper)
    e1 /= np.linalg.norm(e1)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([d, e1, _cross3(d, e1)])
    T[:3, 3] = np.asarray(point, dtype=float)
    return T


def _direction(phi: float, theta: float) -> FloatArray:
    return np.array([np.cos(phi) * np.cos(theta), np.sin(phi) * np.cos(theta), np.sin(theta)])


def _residuals_jacobian(p_fit: FloatArray, x: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Residuals (N,) and their Jacobian (N, 5) w.r.t. ``[Y0, Z0, R, φ, θ]`` in the fit frame.

    With ``v = p − P₀``, ``u = v − (v·d) d`` and ``ρ = ‖u‖``: ``∂ρ/∂P₀ = −u/ρ``,
    ``∂ρ/∂d = −(v·d) v/ρ`` and ``∂e/∂R = −1``.
    """
    y0, z0, radius, phi, theta = x
    d = _direction(phi, theta)
    d_phi = np.array([-np.sin(phi) * np.cos(theta), np.cos(phi) * np.cos(theta), 0.0])
    d_theta = np.array([-np.cos(phi) * np.sin(theta), -np.sin(phi) * np.sin(theta), np.cos(theta)])
    v = p_fit - np.array([0.0, y0, z0])
    along = v @ np.column_stack([d, d_phi, d_theta])  # v·d, v·∂d/∂φ, v·∂d/∂θ
    vd = along[:, 0]
    u1, u2 = v[:, 1] - vd * d[1], v[:, 2] - vd * d[2]
    u0 = v[:, 0] - vd * d[0]
    rho = np.maximum(np.sqrt(u0 * u0 + u1 * u1 + u2 * u2), 1e-12)
    J = np.empty((len(p_fit), 5))
    J[:, 0] = -u1 / rho
    J[:, 1] = -u2 / rho
    J[:, 2] = -1.0
    scale = -vd / rho  # ∂ρ/∂d = −(v·d) v/ρ, projected on ∂d/∂φ and ∂d/∂θ
    J[:, 3] = scale * along[:, 1]
    J[:, 4] = scale * along[:, 2]
    return rho - radius, J


def _axis_residuals_jacobian(p_fit: FloatArray, radius: float) -> tuple[FloatArray, FloatArray]:
    """:func:`_residuals_jacobian` at ``x = (0, 0, R, 0, 0)``, the re-centred frame of :func:`_lm_local`.

    There ``d = e_x``, ``∂d/∂φ = e_y``, ``∂d/∂θ = e_z`` and ``u = (0, y, z)``, so with
    ``ρ = √(y² + z²)``: ``J = [−y/ρ, −z/ρ, −1, −x y/ρ, −x z/ρ]`` (the same values, a
    few passes over the points instead of a dozen).
    """
    x, y, z = p_fit[:, 0], p_fit[:, 1], p_fit[:, 2]
    rho = np.maximum(np.sqrt(y * y + z * z), 1e-12)
    J = np.empty((len(p_fit), 5))
    np.divide(-y, rho, out=J[:, 0])
    np.divide(-z, rho, out=J[:, 1])
    J[:, 2] = -1.0
    np.multiply(x, J[:, 0], out=J[:, 3])
    np.multiply(x, J[:, 1], out=J[:, 4])
    return rho - radius, J


def _to_fit(points: FloatArray, T_world_fit: FloatArray) -> FloatArray:
    return (points - T_world_fit[:3, 3]) @ T_world_fit[:3, :3]


def _check_points(points: ArrayLike, minimum: int) -> FloatArray:
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise InputError(f"points must have shape (N, 3), got {p.shape}")
    if len(p) < minimum:
        raise InputError(f"a cylinder fit needs at least {minimum} points, got {len(p)}")
    if not np.all(np.isfinite(p)):
        raise InputError("points hold NaN or inf values; drop them before fitting")
    return p


def _unpack_init(init: CylinderInit) -> tuple[FloatArray, FloatArray, float]:
    if isinstance(init, CylinderFit):
        return init.point, init.direction, init.radius_m
    if not isinstance(init, tuple | list) or len(init) != 3:
        raise InputError("init must be a CylinderFit or (point, direction, radius)")
    point, direction, radius = init
    d: FloatArray = np.asarray(direction, dtype=np.float64)
    return np.asarray(point, dtype=np.float64), d / np.linalg.norm(d), float(radius)


def _finish(
    points: FloatArray,
    weights: FloatArray,
    inliers: BoolArray,
    T_world_fit: FloatArray,
    x: FloatArray,
    n_iterations: int,
    converged: bool,
) -> CylinderFit:
    """Covariance, σ0 and RMSE at the solution ``x`` over the inliers."""
    p_fit = _to_fit(points[inliers], T_world_fit)
    w = weights[inliers] / np.mean(weights[inliers])
    on_axis = not np.any(x[[0, 1, 3, 4]])  # the robust fit's re-centred frame
    e, J = (
        _axis_residuals_jacobian(p_fit, float(x[2])) if on_axis else _residuals_jacobian(p_fit, x)
    )
    n = len(e)
    sigma0 = float(np.sqrt(np.sum(w * e**2) / (n - 5)))
    normal = J.T @ (w[:, None] * J)
    covariance = np.asarray(sigma0**2 * np.linalg.pinv(normal), dtype=np.float64)
    d = T_world_fit[:3, :3] @ _direction(x[3], x[4])
    p0 = T_world_fit[:3, :3] @ np.array([0.0, x[0], x[1]]) + T_world_fit[:3, 3]
    centroid = points[inliers].mean(axis=0)
    point = p0 + ((centroid - p0) @ d) * d
    return CylinderFit(
        point=point,
        direction=d,
        radius_m=float(abs(x[2])),
        covariance=covariance,
        radius_sigma_m=float(np.sqrt(covariance[2, 2])),
        sigma0_m=sigma0,
        rmse_m=float(np.sqrt(np.mean(e**2))),
        inliers=inliers,
        n_iterations=n_iterations,
        converged=converged,
        T_world_fit=T_world_fit,
    )


def fit_cylinder_paper(points: ArrayLike, init: CylinderInit | None = None) -> CylinderFit:
    """The LiDAR paper's fit: unweighted Levenberg–Marquardt over ``[Y0, Z0, R, φ, θ]``.

    The paper's pipe ran along x and its axis point had X fixed.  Here the fixed
    coordinate is the world axis nearest the initial axis direction (x without
    ``init``, the paper's case), the axes being cycled (x→y→z) so that it is the
    fit frame's x; the fixed value is the points' mean along it.

    Parameters
    ----------
    points : array-like, shape (N, 3)
        Points on the pipe wall, m.
    init : CylinderFit or (point, direction, radius), optional
        Start; by default the axis along x through the points' mean y, z, and the
        mean distance from it as the radius.

    Returns
    -------
    CylinderFit
        All points are inliers; ``T_world_fit`` is the cycled world frame moved to
        the points' mean along the fixed axis; ``σ0 = sqrt(Σeᵢ²/(n − 5))`` and the
        covariance is ``σ0² (JᵀJ)⁻¹`` of ``[Y0, Z0, R, φ, θ]`` in that frame.
    """
    p = _check_points(points, 6)
    if init is None:
        axis, start = 0, None
    else:
        start = _unpack_init(init)
        axis = int(np.argmax(np.abs(start[1])))
    T = np.eye(4)
    T[:3, :3] = np.roll(np.eye(3), axis, axis=0)  # columns: e_axis, e_axis+1, e_axis+2
    T[:3, 3] = T[:3, 0] * p[:, axis].mean()
    p_fit = _to_fit(p, T)
    if start is None:
        yz = p_fit[:, 1:].mean(axis=0)
        radius = float(np.mean(np.linalg.norm(p_fit[:, 1:] - yz, axis=1)))
        x0 = np.array([yz[0], yz[1], radius, 0.0, 0.0])
    else:
        p0, d = _to_fit(start[0][None, :], T)[0], T[:3, :3].T @ start[1]
        d = d if d[0] > 0 else -d
        p0 = p0 - (p0[0] / d[0]) * d
        x0 = np.array([p0[1], p0[2], start[2], np.arctan2(d[1], d[0]), np.arcsin(d[2])])
    result = least_squares(
        lambda x: _residuals_jacobian(p_fit, x)[0],
        x0,
        jac=lambda x: _residuals_jacobian(p_fit, x)[1],
        method="lm",
    )
    inliers = np.ones(len(p), dtype=bool)
    njev = int(result.njev or result.nfev)
    return _finish(p, np.ones(len(p)), inliers, T, result.x, njev, bool(result.status > 0))


def _lm_local(
    points: FloatArray,
    weights: FloatArray,
    point: FloatArray,
    direction: FloatArray,
    radius: float,
    max_iterations: int,
) -> tuple[FloatArray, FloatArray, float, int, bool]:
    """Weighted LM whose frame follows the current axis (no singularity for any direction).

    Each iteration solves ``(JᵀWJ + λ diag(JᵀWJ)) δ = −JᵀWe`` at ``x = (0, 0, R, 0, 0)``
    in the axis frame, moves the axis by ``δ`` and re-centres the frame on it; ``λ``
    grows tenfold on a rejected step and shrinks tenfold on an accepted one.  It stops
    when a step's predicted or actual cost decrease is below 1e-12 of the cost, or
    the step below 1e-10 (1 + R).
    Returns the axis point, direction, radius, iterations and whether it converged.
    """
    lam = 1e-3
    T = axis_frame(point, direction)
    x = np.array([0.0, 0.0, radius, 0.0, 0.0])
    e, J = _axis_residuals_jacobian(_to_fit(points, T), radius)
    cost = float(np.sum(weights * e**2))
    for iteration in range(1, max_iterations + 1):
        A = J.T @ (weights[:, None] * J)
        g = J.T @ (weights * e)
        while True:
            step = np.linalg.solve(A + lam * np.diag(np.diag(A) + 1e-12), -g)
            if -float(g @ step) <= 1e-12 * max(cost, 1e-300):  # predicted gain: nothing left
                return T[:3, 3], T[:3, 0], float(x[2]), iteration, True
            x_new = x + step
            p0 = T[:3, :3] @ np.array([0.0, x_new[0], x_new[1]]) + T[:3, 3]
            d_new = T[:3, :3] @ _direction(x_new[3], x_new[4])
            T_new = axis_frame(p0, d_new)
            x_try = np.array([0.0, 0.0, x_new[2], 0.0, 0.0])
            e_new, J_new = _axis_residuals_jacobian(_to_fit(points, T_new), float(x_new[2]))
            cost_new = float(np.sum(weights * e_new**2))
            if cost_new <= cost or lam > 1e10:
                break
            lam *= 10.0
        small = np.all(np.abs(step) <= 1e-10 * (1.0 + abs(x[2])))
        relative = (cost - cost_new) <= 1e-12 * max(cost, 1e-300)
        if cost_new <= cost:
            T, x, e, J = T_new, x_try, e_new, J_new
            cost, lam = cost_new, max(lam / 10.0, 1e-12)
        if small or relative or lam > 1e10:
            return T[:3, 3], T[:3, 0], float(x[2]), iteration, bool(small or relative)
    return T[:3, 3], T[:3, 0], float(x[2]), max_iterations, False


def _weights(n: int, weights: ArrayLike | None, sigmas: ArrayLike | None) -> FloatArray:
    w = np.ones(n)
    if weights is not None:
        given = np.asarray(weights, dtype=float)
        if given.shape != (n,) or np.any(~np.isfinite(given)) or np.any(given < 0):
            raise InputError(
                f"weights must be finite, >= 0 and of shape ({n},), got shape {given.shape}"
            )
        w = w * given
    if sigmas is not None:
        sig = np.asarray(sigmas, dtype=float)
        if sig.shape != (n,) or np.any(~np.isfinite(sig)) or np.any(sig <= 0):
            raise InputError(
                f"sigmas must be finite, > 0 and of shape ({n},), got shape {sig.shape}"
            )
        w = w / sig**2
    return w


def _gate(
    points: FloatArray,
    w: FloatArray,
    inliers: BoolArray,
    point: FloatArray,
    d: FloatArray,
    r: float,
) -> BoolArray:
    """Points whose normalised residual ``|eᵢ √wᵢ|`` is below k × the inliers' robust scale."""
    z = np.abs(cylinder_residuals(points, point, d, r)) * np.sqrt(w / np.mean(w[inliers]))
    round_off = 1e-9 * max(r, 1.0)  # the floor of the scale on noise-free data
    scale = max(_MAD_TO_SIGMA * float(np.median(z[inliers])), round_off)
    return (w > 0) & (z <= _GATE_K * scale)


def _settle(
    p: FloatArray,
    w: FloatArray,
    inliers: BoolArray,
    point: FloatArray,
    d: FloatArray,
    radius: float,
    max_iterations: int,
    *,
    robust: bool = True,
) -> tuple[FloatArray, FloatArray, float, BoolArray, int, bool, bool]:
    """Solve on the inliers and re-gate until the gate changes fewer than ``_SETTLED_FRACTION``.

    Returns the axis point, direction, radius, the inliers of the last solve,
    the LM iterations, whether the last solve converged and the gate settled
    (one solve and no gating without ``robust``).
    """
    total, converged = 0, False
    for _ in range(_MAX_GATE_ROUNDS if robust else 1):
        if np.count_nonzero(inliers) < 6:
            raise EstimationError(
                f"only {np.count_nonzero(inliers)} points fit the cylinder; need 6"
            )
        point, d, radius, iterations, converged = _lm_local(
            p[inliers], w[inliers], point, d, radius, max_iterations
        )
        total += iterations
        if not robust:
            return point, d, radius, inliers, total, converged, converged
        gated = _gate(p, w, inliers, point, d, radius)
        if np.count_nonzero(gated != inliers) <= _SETTLED_FRACTION * np.count_nonzero(inliers):
            return point, d, radius, inliers, total, converged, converged
        inliers = gated
    return point, d, radius, inliers, total, False, False


def fit_cylinder(
    points: ArrayLike,
    *,
    weights: ArrayLike | None = None,
    sigmas: ArrayLike | None = None,
    init: CylinderInit | None = None,
    radius_range: tuple[float, float] | None = None,
    robust: bool = True,
    max_iterations: int = 50,
    seed: int = 0,
) -> CylinderFit:
    """Weighted, gated Levenberg–Marquardt cylinder fit for any axis direction.

    Parameters
    ----------
    points : array-like, shape (N, 3)
        Points on the surface (any frame), m.
    weights : array-like, shape (N,), optional
        Non-negative weights (0 drops a point), multiplied with ``1/σᵢ²``; the product
        is normalised to mean 1 over the inliers, so ``σ0`` stays in metres.
    sigmas : array-like, shape (N,), optional
        1σ radial noise of each point (from range and incidence), m.
    init : CylinderFit or (point, direction, radius), optional
        Start; by default RANSAC on point+normal pairs
        (:func:`pipeslam.cylinder_ransac.ransac_cylinder`, least-median score).
    radius_range : (min, max), optional
        Allowed radii (m); hypotheses outside are discarded and a result outside raises.
    robust : bool
        Iterate inlier gating ``|eᵢ/σᵢ| < 3 ŝ`` (``ŝ`` = 1.4826 × median over the inliers)
        until it changes fewer than 0.1 % of the inliers (more than 3000 points: first
        on a fixed random 1500 of them, then on all); otherwise one solve over all
        points with ``w > 0``.
    max_iterations : int
        Levenberg–Marquardt iterations per solve.
    seed : int
        Seed of the RANSAC initialisation.

    Returns
    -------
    CylinderFit
        Covariance ``σ0² (JᵀWJ)⁻¹`` over the inliers in the axis frame at ``point``.

    Raises
    ------
    InputError
        Bad shapes, non-finite values, too few points.
    EstimationError
        No hypothesis or a result outside ``radius_range``, or too few inliers.
    """
    p = _check_points(points, 6 if init is not None else 10)
    w = _weights(len(p), weights, sigmas)
    if init is None:
        sample = p[np.random.default_rng(seed).permutation(len(p))[:4000]]
        normals, _ = estimate_normals(p, at=sample)
        point, d, radius, _ = ransac_cylinder(sample, normals, radius_range=radius_range, seed=seed)
    else:
        point, d, radius = _unpack_init(init)
    inliers = _gate(p, w, w > 0, point, d, radius) if robust else w > 0
    total = 0
    if robust and len(p) > 2 * _SETTLE_POINTS:  # the gate settles on a fixed subsample first
        sub = np.sort(np.random.default_rng(seed).choice(len(p), _SETTLE_POINTS, replace=False))
        point, d, radius, kept, total, _, _ = _settle(
            p[sub], w[sub], inliers[sub], point, d, radius, max_iterations
        )
        scale_from = np.zeros(len(p), dtype=bool)
        scale_from[sub[kept]] = True
        inliers = _gate(p, w, scale_from, point, d, radius)
    point, d, radius, inliers, iterations, converged, _ = _settle(
        p, w, inliers, point, d, radius, max_iterations, robust=robust
    )
    total += iterations
    if radius_range is not None and not radius_range[0] <= radius <= radius_range[1]:
        raise EstimationError(
            f"fitted radius {radius:.6g} m is outside the radius range {list(radius_range)}"
        )
    d = d if d[int(np.argmax(np.abs(d)))] > 0 else -d
    centroid = p[inliers].mean(axis=0)
    T = axis_frame(point + ((centroid - point) @ d) * d, d)
    return _finish(p, w, inliers, T, np.array([0.0, 0.0, radius, 0.0, 0.0]), total, converged)
