"""The wall model of one ring and its exact Jacobian (used by :mod:`pipeslam.frontend.ring_fit`).

Parameters p = (a_y, a_z, τ_y, τ_z, R, c, s), shape (7,): the pipe axis
crosses the ring frame's x = 0 plane at A = (0, a_y, a_z) with direction
d ∝ (1, tan τ_y, tan τ_z); the wall is r(φ) = R + c·cos 2φ + s·sin 2φ about
it.  For points Pᵢ (N, 3) in the ring frame (m), with qᵢ = Pᵢ − A,
wᵢ = qᵢ − (qᵢ·d̂)d̂ and φᵢ = atan2(w_z, w_y), the residual is
eᵢ = ‖wᵢ‖ − r(φᵢ) (m, + outward).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["wall_residuals", "wall_residuals_jacobian"]

FloatArray = NDArray[np.float64]

_E_Y, _E_Z = np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0])


def _geometry(
    p: FloatArray, points: FloatArray
) -> tuple[FloatArray, float, FloatArray, FloatArray, FloatArray, FloatArray]:
    """d̂ (3,), ‖d‖, q (N, 3), q·d̂ (N,), w (N, 3), φ (N,) of the axis in ``p``."""
    d = np.array([1.0, np.tan(p[2]), np.tan(p[3])])
    norm_d = float(np.linalg.norm(d))
    d_hat = d / norm_d
    q = points - np.array([0.0, p[0], p[1]])
    s = q @ d_hat
    w = q - s[:, None] * d_hat
    phi = np.arctan2(w[:, 2], w[:, 1])
    return d_hat, norm_d, q, s, w, phi


def wall_residuals(p: FloatArray, points: FloatArray) -> FloatArray:
    """e (N,): distance from the axis minus r(φ)."""
    *_, w, phi = _geometry(p, points)
    return np.linalg.norm(w, axis=1) - (p[4] + p[5] * np.cos(2 * phi) + p[6] * np.sin(2 * phi))


def wall_residuals_jacobian(p: FloatArray, points: FloatArray) -> tuple[FloatArray, FloatArray]:
    """e (N,) and ∂e/∂p (N, 7).

    ∂w/∂A = −(I − d̂d̂ᵀ), ∂w/∂d̂ = −((q·d̂)I + d̂qᵀ), ∂d̂/∂τ_y = (I − d̂d̂ᵀ)e_y·sec²τ_y/‖d‖;
    ∂e = n·∂w − r′(φ)·∂φ with ∂φ = (w_y ∂w_z − w_z ∂w_y)/(w_y² + w_z²).
    """
    d_hat, norm_d, q, s, w, phi = _geometry(p, points)
    rho = np.linalg.norm(w, axis=1)
    n = w / rho[:, None]
    k_y, k_z = (1.0 + np.tan(p[2]) ** 2) / norm_d, (1.0 + np.tan(p[3]) ** 2) / norm_d
    cos2, sin2 = np.cos(2 * phi), np.sin(2 * phi)
    J = np.empty((points.shape[0], 7))
    # n ⟂ d̂, so n·∂w reduces to −n_y, −n_z, −(q·d̂)·n_y·k_y, −(q·d̂)·n_z·k_z
    J[:, 0], J[:, 1] = -n[:, 1], -n[:, 2]
    J[:, 2], J[:, 3] = -s * n[:, 1] * k_y, -s * n[:, 2] * k_z
    J[:, 4], J[:, 5], J[:, 6] = -1.0, -cos2, -sin2
    if p[5] != 0.0 or p[6] != 0.0:
        perp_y, perp_z = _E_Y - d_hat[1] * d_hat, _E_Z - d_hat[2] * d_hat
        dW = np.empty((points.shape[0], 4, 3))
        dW[:, 0] = -perp_y
        dW[:, 1] = -perp_z
        dW[:, 2] = -k_y * (s[:, None] * perp_y + (q[:, 1] - d_hat[1] * s)[:, None] * d_hat)
        dW[:, 3] = -k_z * (s[:, None] * perp_z + (q[:, 2] - d_hat[2] * s)[:, None] * d_hat)
        rho_yz2 = w[:, 1] ** 2 + w[:, 2] ** 2
        d_phi = (w[:, 1, None] * dW[:, :, 2] - w[:, 2, None] * dW[:, :, 1]) / rho_yz2[:, None]
        J[:, :4] -= (2.0 * (p[6] * cos2 - p[5] * sin2))[:, None] * d_phi
    return rho - (p[4] + p[5] * cos2 + p[6] * sin2), J
