"""Torus (bend) factor: the wall points a keyframe saw inside a bend lie on the bend's torus.

Variables: ``X(k) = T_map_base = (R_x, t_x)``, ``B(j) = T_map_bend = (R_b, t_b)``
(bend frame: origin at the bend's centre of curvature, z normal to the bend
plane, so the centreline is the circle of radius ``c`` about z in the z = 0
plane) and ``Q(j) = [c, r]`` (bend radius and pipe radius, m).  For wall
points ``p_i`` (N, 3) in the base frame,

    q_i = B⁻¹ · X · p_i = R_bᵀ (R_x p_i + t_x − t_b)          (bend frame)
    ρ_i = √(q_ix² + q_iy²),   s_i = √((ρ_i − c)² + q_iz²)
    e_i = s_i − r                                              (N,) m

the geometric point-to-torus distance, each whitened by its own ``σ_i``.
With the unit wall normal ``g_i = ((ρ_i − c)/s_i · (q_ix, q_iy)/ρ_i, q_iz/s_i)``
(bend frame) and ``h_i = R_xᵀ R_b g_i`` (base frame), the Jacobians for right
perturbations ``T·Exp([ω, v])`` are

    ∂e_i/∂ω_x = p_i × h_i,   ∂e_i/∂v_x = h_i,
    ∂e_i/∂φ_b = g_i × q_i,   ∂e_i/∂u_b = −g_i,
    ∂e_i/∂c = −(ρ_i − c)/s_i,   ∂e_i/∂r = −1.

Why it matters: the torus leaves a pose free to slide along the arc only
together with its heading (a rotation about the bend's z), so with the
heading change the IMU measured it fixes how far the base travelled along
the arc: the encoder's scale, which nothing sees in a straight pipe.  That
rotation about z is also the bend frame's own gauge (:func:`make_bend_gauge_factor`).
"""

from __future__ import annotations

from functools import partial

import gtsam
import numpy as np
from numpy.typing import ArrayLike

from ._common import Kernel, check_points, check_sigmas, cross_rows, robust_residual, scale_rows

__all__ = ["make_bend_gauge_factor", "make_torus_factor", "torus_error"]

_RHO_MIN = 1e-9


def torus_error(
    points_base: np.ndarray,
    sigmas: np.ndarray,
    kernel: Kernel,
    kernel_width: float,
    this: gtsam.CustomFactor,
    values: gtsam.Values,
    jacobians: list[np.ndarray] | None,
) -> np.ndarray:
    """Point-to-torus distances (N,) m of ``points_base``; fills Jacobians (N,6), (N,6), (N,2)."""
    key_x, key_b, key_q = this.keys()
    M_x = values.atPose3(key_x).matrix()
    M_b = values.atPose3(key_b).matrix()
    c, r = (float(v) for v in values.atVector(key_q))
    R_bt = M_b[:3, :3].T
    R_bx = R_bt @ M_x[:3, :3]
    q = points_base @ R_bx.T + R_bt @ (M_x[:3, 3] - M_b[:3, 3])
    rho = np.maximum(np.sqrt(q[:, 0] ** 2 + q[:, 1] ** 2), _RHO_MIN)
    d = rho - c
    s = np.maximum(np.sqrt(d**2 + q[:, 2] ** 2), _RHO_MIN)
    u = (s - r) / sigmas
    if kernel == "none":
        psi, dpsi = u, None
    else:
        psi, dpsi = robust_residual(u, kernel, kernel_width)
    if jacobians is not None:
        g = np.empty_like(q)
        g[:, 0] = d / s * q[:, 0] / rho
        g[:, 1] = d / s * q[:, 1] / rho
        g[:, 2] = q[:, 2] / s
        J_x = np.empty((len(q), 6))
        J_x[:, 3:] = g @ R_bx
        J_x[:, :3] = cross_rows(points_base, J_x[:, 3:])
        J_b = np.empty((len(q), 6))
        J_b[:, :3] = cross_rows(g, q)
        J_b[:, 3:] = -g
        J_q = np.column_stack([-d / s, -np.ones(len(q))])
        scale_rows(dpsi, J_x, J_b, J_q)
        jacobians[0], jacobians[1], jacobians[2] = J_x, J_b, J_q
    return sigmas * psi


def make_torus_factor(
    key_x: int,
    key_b: int,
    key_q: int,
    points_base: ArrayLike,
    sigmas_m: ArrayLike,
    *,
    kernel: Kernel = "none",
    kernel_width: float = 3.0,
) -> gtsam.CustomFactor:
    """One vectorised torus factor for the wall points one keyframe saw in a bend.

    Parameters
    ----------
    key_x, key_b, key_q : int
        Keys of ``X(k)`` (``T_map_base``), ``B(j)`` (``T_map_bend``), ``Q(j)`` (``[c, r]``).
    points_base : array-like, shape (N, 3)
        Wall points in the base frame (m).
    sigmas_m : float or array-like, shape (N,)
        Each point's sigma of its distance to the wall (m).
    kernel, kernel_width
        Per-point robust kernel (``"none"``, ``"huber"``, ``"cauchy"``) and its
        threshold in sigmas.
    """
    p = check_points(points_base, "torus points_base")
    sig = check_sigmas(sigmas_m, "torus sigmas_m", p.shape[0])
    func = partial(torus_error, p, sig, kernel, kernel_width)
    return gtsam.CustomFactor(gtsam.noiseModel.Diagonal.Sigmas(sig), [key_x, key_b, key_q], func)


def make_bend_gauge_factor(
    key_b: int, T_map_bend: gtsam.Pose3, sigma_rad: float
) -> gtsam.PriorFactorPose3:
    """Built-in prior fixing only the bend frame's rotation about its own z (the torus's symmetry).

    ``PriorFactorPose3`` at ``T_map_bend`` with ``sigma_rad`` on the tangent's
    rz and 1e3 (rad, m: no information next to the points) on the other five.
    """
    s = check_sigmas(sigma_rad, "bend gauge sigma_rad", 1)[0]
    sigmas = np.array([1e3, 1e3, s, 1e3, 1e3, 1e3])
    return gtsam.PriorFactorPose3(key_b, T_map_bend, gtsam.noiseModel.Diagonal.Sigmas(sigmas))
