"""Axis-line factor: a keyframe's locally fitted pipe axis, as an exact line constraint.

A keyframe's local cylinder fit measures, in its base frame, an axis line
through ``p`` (3,) with unit direction ``d`` (3,), and the 4×4 covariance of
its offset and direction in a basis ``U = [u₁; u₂]`` (2, 3) perpendicular to
``d``.  Variables: ``X(k) = T_map_base = (R_x, t_x)`` and ``A(j) =
T_map_axis = (R_a, t_a)`` (x along the piece's axis, origin on it).  The
piece's axis in the base frame has direction and origin

    a = R_xᵀ R_a e_x,     o = R_xᵀ (t_a − t_x),

and meets the plane through ``p`` perpendicular to ``d`` at
``q = o + λ a``, ``λ = d·(p − o) / (d·a)``.  The error (4,) is

    e = [U a,  U (q − p)]      (sines of the direction error, rad; offset, m)

exactly the fit's parameters ``(φ, θ, Y0, Z0)`` when ``U`` is the fit
frame's ``[e₁; e₂]``, so the fit's own covariance is the noise model.  Unlike
``BetweenFactorPose3(X, A)`` with "free" roll and axial components (see
:func:`pipeslam.factors.cylinder.make_axis_fit_factors`) no component is
free and nothing couples the axial position into the error through Pose3's
Logmap (``V(ω)⁻¹ t``), so the factor never needs refreshing and carries no
spurious information along the axis.  It is invariant under ``d → −d``.
The same fit's radius enters as a prior on the piece's radius ``R(j)`` with the
σ of :func:`radius_measurement_sigma`.

Jacobians for right perturbations ``T·Exp([ω, v])`` (X) and ``T·Exp([φ, u])``
(A), with ``R_xa = R_xᵀ R_a``, ``c = d·a`` and ``P = U − (U a) dᵀ / c``:

    ∂a/∂ω = [a]×,  ∂a/∂φ = −R_xa [e_x]×,  ∂o/∂ω = [o]×,  ∂o/∂v = −I,  ∂o/∂u = R_xa,
    ∂(U a) = U ∂a,   ∂(U (q − p)) = P (∂o + λ ∂a).
"""

from __future__ import annotations

from functools import partial

import gtsam
import numpy as np
from numpy.typing import ArrayLike

from pipeslam.cylinder import CylinderFit
from pipeslam.errors import InputError
from pipeslam.geometry import skew

from ._common import pose_rt

__all__ = ["axis_line_error", "axis_line_measurement", "make_axis_line_factor", "radius_measurement_sigma"]

_SKEW_EX = skew(np.array([1.0, 0.0, 0.0]))
_MIN_COS = 1e-3


def axis_line_error(
    d: np.ndarray,
    p: np.ndarray,
    U: np.ndarray,
    this: gtsam.CustomFactor,
    values: gtsam.Values,
    jacobians: list[np.ndarray] | None,
) -> np.ndarray:
    """Error ``[U a, U (q − p)]`` (4,) of the piece axis against the measured line; Jacobians (4, 6), (4, 6)."""
    key_x, key_a = this.keys()
    R_x, t_x = pose_rt(values, key_x)
    R_a, t_a = pose_rt(values, key_a)
    R_xa = R_x.T @ R_a
    a = R_xa[:, 0]
    o = R_x.T @ (t_a - t_x)
    c = float(d @ a)
    if abs(c) < _MIN_COS:  # the piece axis is perpendicular to the fitted one: a gross outlier
        c = _MIN_COS if c >= 0.0 else -_MIN_COS
    lam = float(d @ (p - o)) / c
    Ua = U @ a
    if jacobians is not None:
        P = U - np.outer(Ua, d) / c
        da_dw = skew(a)
        da_dphi = -R_xa @ _SKEW_EX
        J_x = np.zeros((4, 6))
        J_x[:2, :3] = U @ da_dw
        J_x[2:, :3] = P @ (skew(o) + lam * da_dw)
        J_x[2:, 3:] = -P
        J_a = np.zeros((4, 6))
        J_a[:2, :3] = U @ da_dphi
        J_a[2:, :3] = lam * (P @ da_dphi)
        J_a[2:, 3:] = P @ R_xa
        jacobians[0], jacobians[1] = J_x, J_a
    return np.concatenate([Ua, U @ (o + lam * a - p)])


def make_axis_line_factor(
    key_x: int,
    key_a: int,
    direction_base: ArrayLike,
    point_base: ArrayLike,
    basis_base: ArrayLike,
    covariance: ArrayLike,
) -> gtsam.CustomFactor:
    """Axis-line factor between ``X(k)`` and the piece's axis frame ``A(j)``.

    Parameters
    ----------
    key_x, key_a : int
        Keys of ``T_map_base`` and ``T_map_axis``.
    direction_base : array-like, shape (3,)
        Fitted axis direction in the base frame (either sign).
    point_base : array-like, shape (3,)
        Fitted axis point in the base frame (m), where the offset is measured.
    basis_base : array-like, shape (2, 3)
        Rows ``u₁, u₂``: orthonormal, perpendicular to the direction.
    covariance : array-like, shape (4, 4)
        Covariance of ``[direction along u₁, u₂ (rad); offset along u₁, u₂ (m)]``.
    """
    d = np.asarray(direction_base, dtype=float)
    p = np.asarray(point_base, dtype=float)
    U = np.asarray(basis_base, dtype=float)
    cov = np.asarray(covariance, dtype=float)
    if d.shape != (3,) or p.shape != (3,) or U.shape != (2, 3) or cov.shape != (4, 4):
        raise InputError(
            f"axis line needs direction (3,), point (3,), basis (2, 3), covariance (4, 4); "
            f"got {d.shape}, {p.shape}, {U.shape}, {cov.shape}"
        )
    d = d / np.linalg.norm(d)
    if not np.allclose(U @ U.T, np.eye(2), atol=1e-9) or np.abs(U @ d).max() > 1e-9:
        raise InputError("axis line basis_base must be two orthonormal rows perpendicular to the direction")
    if not np.all(np.isfinite(cov)) or np.linalg.eigvalsh(0.5 * (cov + cov.T)).min() <= 0.0:
        raise InputError("axis line covariance must be finite and positive definite")
    noise = gtsam.noiseModel.Gaussian.Covariance(0.5 * (cov + cov.T))
    return gtsam.CustomFactor(noise, [key_x, key_a], partial(axis_line_error, d, p, U))


def axis_line_measurement(
    fit: CylinderFit,
    points: np.ndarray,
    n_frames: int,
    *,
    sigma_scale: float = 1.0,
    floor_direction_rad: float = 0.0,
    floor_offset_m: float = 0.0,
    jitter_m: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Basis (2, 3) ⟂ a cylinder fit's axis and the 4×4 covariance of [direction (rad), offset (m)] along it.

    The fit's covariance of ``[Y0, Z0, R, φ, θ]`` is in its own frame
    (columns ``[d, e₁, e₂]``), so rows ``e₁, e₂`` (re-orthogonalised against
    the final direction) carry ``(φ, θ, Y0, Z0)``.  It is scaled by
    ``sigma_scale²`` and the floors' variances are added.  Points ``points``
    (N, 3) gathered from ``n_frames > 1`` frames placed by dead reckoning
    inherit their lateral misregistration ``σ_j = jitter_m``, which the fit
    cannot see: like a line fitted through n frames spread over the points'
    axial span L, it adds ``σ_j²·12/(n L²)`` to the direction variance and
    ``σ_j²/n`` to the offset variance.
    """
    d = fit.direction
    e1 = fit.T_world_fit[:3, 1] - (fit.T_world_fit[:3, 1] @ d) * d
    e1 /= np.linalg.norm(e1)
    basis = np.vstack([e1, np.cross(d, e1)])
    idx = [3, 4, 0, 1]
    var_dir = floor_direction_rad**2
    var_off = floor_offset_m**2
    if n_frames > 1 and jitter_m > 0.0:
        span = max(float(np.ptp(points[fit.inliers] @ d)), 1e-3)
        var_dir += 12.0 * jitter_m**2 / (n_frames * span**2)
        var_off += jitter_m**2 / n_frames
    cov = fit.covariance[np.ix_(idx, idx)] * sigma_scale**2 + np.diag([var_dir, var_dir, var_off, var_off])
    return basis, cov


def radius_measurement_sigma(
    fit: CylinderFit,
    points: np.ndarray,
    keyframe_spacing_m: float,
    sigma_scale: float = 1.0,
    correlated_m: float = 0.0,
) -> float:
    """σ (m) of one keyframe's fitted radius as a prior on its pipe piece's radius ``R(j)``.

    ``σ² = (s σ_fit)² + n_c σ_c²`` with ``σ_fit = fit.radius_sigma_m`` (the
    fit's own ``σ0² (JᵀWJ)⁻¹``: the points' scatter, independent from one
    keyframe to the next, so the ``N`` priors of a piece average it as
    ``σ_fit/√N``), ``s = sigma_scale`` and ``σ_c = correlated_m``, the radius
    error every fit of the same stretch of wall shares (the wall's shape, the
    sensor's error in that viewing geometry), which more keyframes of that
    stretch do not average away.  The fit's wall spans ``L = ptp(dᵀpᵢ)``
    along its axis over the inliers ``pᵢ`` of ``points`` (N, 3), base frame, m;
    keyframes ``Δ = keyframe_spacing_m`` apart see each stretch
    ``n_c = max(1, L/Δ)`` times, so each carries ``n_c σ_c²`` and together
    they count it once: a piece of length ``ℓ ≥ L`` ends with
    ``σ_R² ≈ s² σ̄_fit²/N + σ_c² L/ℓ``.  A bias shared by every keyframe of
    a mission (a calibration error) is averaged too, as ``√(L/ℓ)``: this model
    does not describe it (docs/consistency.md).
    """
    span = float(np.ptp(points[fit.inliers] @ fit.direction)) if np.any(fit.inliers) else 0.0
    n_correlated = max(1.0, span / keyframe_spacing_m)
    return float(np.sqrt((sigma_scale * fit.radius_sigma_m) ** 2 + n_correlated * correlated_m**2))
