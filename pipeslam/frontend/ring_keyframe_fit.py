"""A ring keyframe's cylinder: a warm-started, gated Gauss–Newton fit of all its wall points.

The model, parameters and result are those of
:func:`pipeslam.cylinder.fit_cylinder` (``eᵢ = ‖(Pᵢ − P₀) × d‖ − R``,
``x = [Y0, Z0, R, φ, θ]`` in an axis-following frame, covariance
``σ0²(JᵀWJ)⁻¹`` in the frame at the axis point nearest the inliers'
centroid, ``wᵢ ∝ 1/σᵢ²`` of mean 1 over the inliers), specialised to what a
ring keyframe offers: a start within a fraction of the radius (the last
keyframe's axis, or the rings' own per-frame walls) and thousands of points
with known noise.  So there is no RANSAC and no damping: in the frame
re-centred on the current axis (x along it) the Jacobian rows are simply

    ρᵢ = √(v_y² + v_z²),  J = [−v_y/ρ, −v_z/ρ, −1, −v_x·v_y/ρ, −v_x·v_z/ρ],

``v = Pᵢ`` in that frame; each round gates the points
(``|eᵢ√wᵢ| ≤ 3 × 1.4826·median`` over the current inliers, as
:func:`~pipeslam.cylinder.fit_cylinder` does) and takes a few Gauss–Newton
steps on the inliers, until the gate changes fewer than 0.1 % of them.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from pipeslam.cylinder import CylinderFit, axis_frame
from pipeslam.errors import EstimationError, InputError

__all__ = ["fit_ring_keyframe"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

_GATE_K = 3.0
_MAD_TO_SIGMA = 1.4826
_SETTLED_FRACTION = 1e-3
_MIN_INLIERS = 30


def _local(points: FloatArray, T: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    v = (points - T[:3, 3]) @ T[:3, :3]
    return v[:, 0], v[:, 1], v[:, 2]


def _residuals_jacobian(
    points: FloatArray, T: FloatArray, radius: float
) -> tuple[FloatArray, FloatArray]:
    vx, vy, vz = _local(points, T)
    rho = np.maximum(np.hypot(vy, vz), 1e-12)
    ny, nz = vy / rho, vz / rho
    J = np.column_stack([-ny, -nz, -np.ones_like(rho), -vx * ny, -vx * nz])
    return rho - radius, J


def _step(T: FloatArray, radius: float, delta: FloatArray) -> tuple[FloatArray, float]:
    """The axis frame and radius after a step ``delta`` of ``[Y0, Z0, R, φ, θ]`` in frame ``T``."""
    y0, z0, dr, phi, theta = delta
    d = T[:3, :3] @ np.array(
        [np.cos(phi) * np.cos(theta), np.sin(phi) * np.cos(theta), np.sin(theta)]
    )
    point = T[:3, :3] @ np.array([0.0, y0, z0]) + T[:3, 3]
    return axis_frame(point, d), radius + dr


def _gate(
    points: FloatArray, w: FloatArray, inliers: BoolArray, T: FloatArray, radius: float
) -> BoolArray:
    _, vy, vz = _local(points, T)
    z = np.abs(np.hypot(vy, vz) - radius) * np.sqrt(w / np.mean(w[inliers]))
    scale = max(_MAD_TO_SIGMA * float(np.median(z[inliers])), 1e-9 * max(radius, 1.0))
    return z <= _GATE_K * scale


def fit_ring_keyframe(
    points: FloatArray,
    sigmas: FloatArray,
    point: FloatArray,
    direction: FloatArray,
    radius: float,
    *,
    iterations: int = 3,
    max_rounds: int = 4,
) -> CylinderFit:
    """Fit a cylinder to a keyframe's wall points from a nearby start (module docstring).

    Parameters
    ----------
    points : (N, 3) wall points in the keyframe's base frame, m.
    sigmas : (N,) their wall-normal 1σ noise, m (> 0).
    point, direction, radius : the start: an axis point (3,), direction (3,) and radius (m).
    iterations : Gauss–Newton steps per gating round.
    max_rounds : gating rounds at most.

    Returns
    -------
    CylinderFit
        As :func:`pipeslam.cylinder.fit_cylinder` returns it (direction with its
        largest component positive, ``converged`` when the gate settled).

    Raises
    ------
    InputError
        Shapes that disagree or non-positive sigmas.
    EstimationError
        Fewer than 30 inliers, or a fit that ran away (radius ≤ 0 or not finite).
    """
    p = np.asarray(points, dtype=float)
    s = np.asarray(sigmas, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or s.shape != (len(p),) or not np.all(s > 0):
        raise InputError(
            f"ring keyframe fit: points (N, 3) and sigmas (N,) > 0 expected, got {p.shape}, {s.shape}"
        )
    w = 1.0 / s**2
    T = axis_frame(point, direction)
    inliers = np.ones(len(p), dtype=bool)
    inliers = _gate(p, w, inliers, T, radius)
    settled, total = False, 0
    for _ in range(max_rounds):
        if np.count_nonzero(inliers) < _MIN_INLIERS:
            raise EstimationError(
                f"ring keyframe fit: only {np.count_nonzero(inliers)} inliers; need {_MIN_INLIERS}"
            )
        pi, wi = p[inliers], w[inliers]
        for _ in range(iterations):
            e, J = _residuals_jacobian(pi, T, radius)
            Jw = J * wi[:, None]
            delta = np.asarray(
                np.linalg.solve(Jw.T @ J + 1e-12 * np.eye(5), -(Jw.T @ e)), dtype=np.float64
            )
            T, radius = _step(T, radius, delta)
            total += 1
        if not (np.isfinite(radius) and radius > 0):
            raise EstimationError(f"ring keyframe fit ran away (radius {radius:.3g} m)")
        gated = _gate(p, w, inliers, T, radius)
        changed = np.count_nonzero(gated != inliers)
        inliers = gated
        if changed <= _SETTLED_FRACTION * np.count_nonzero(inliers):
            settled = True
            break
    return _result(p, w, inliers, T, radius, total, settled)


def _result(
    p: FloatArray,
    w: FloatArray,
    inliers: BoolArray,
    T: FloatArray,
    radius: float,
    n_iterations: int,
    settled: bool,
) -> CylinderFit:
    """The fit in the frame at the axis point nearest the inliers' centroid, with σ0 and covariance."""
    d = T[:3, 0] if T[int(np.argmax(np.abs(T[:3, 0]))), 0] > 0 else -T[:3, 0]
    centroid = p[inliers].mean(axis=0)
    point = T[:3, 3] + ((centroid - T[:3, 3]) @ d) * d
    T_fit = axis_frame(point, d)
    wi = w[inliers] / np.mean(w[inliers])
    e, J = _residuals_jacobian(p[inliers], T_fit, radius)
    n = len(e)
    sigma0 = float(np.sqrt(np.sum(wi * e**2) / (n - 5)))
    covariance = np.asarray(sigma0**2 * np.linalg.pinv(J.T @ (wi[:, None] * J)), dtype=np.float64)
    return CylinderFit(
        point=point,
        direction=d,
        radius_m=float(radius),
        covariance=covariance,
        radius_sigma_m=float(np.sqrt(covariance[2, 2])),
        sigma0_m=sigma0,
        rmse_m=float(np.sqrt(np.mean(e**2))),
        inliers=inliers,
        n_iterations=n_iterations,
        converged=settled,
        T_world_fit=T_fit,
    )
