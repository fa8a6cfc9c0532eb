"""Cylinder factor: the wall points a keyframe saw lie on its pipe piece's cylinder.

Variables: ``X(k) = T_map_base = (R_x, t_x)``, ``A(j) = T_map_axis = (R_a, t_a)``
(axis frame: x along the pipe axis, origin on it) and ``R(j) = [r]`` (m).
For wall points ``p_i`` (N, 3) in the base frame,

    q_i = A⁻¹ · X · p_i = R_aᵀ (R_x p_i + t_x − t_a)      (axis frame)
    e_i = √(q_iy² + q_iz²) − r                             (N,) m

the geometric point-to-surface distance (not the algebraic ρ² − r², whose
minimiser biases the radius), each whitened by its own ``σ_i``.  With
``ρ_i = √(q_iy² + q_iz²)``, ``g_i = (0, q_iy, q_iz)/ρ_i`` (axis frame) and
``h_i = R_xᵀ R_a g_i`` (base frame), the Jacobians for right perturbations
``T·Exp([ω, v])`` are

    ∂e_i/∂ω_x = p_i × h_i,   ∂e_i/∂v_x = h_i,
    ∂e_i/∂φ_a = g_i × q_i,   ∂e_i/∂u_a = −g_i,   ∂e_i/∂r = −1.

One vectorised ``CustomFactor`` per keyframe; an optional per-point robust
kernel (:func:`pipeslam.factors._common.robust_residual`: GTSAM's
``noiseModel.Robust`` would weigh all N points by one weight).  With a kernel
the point Hessian is ~N/σ² (1e7 and more), so Levenberg–Marquardt needs
``setDiagonalDamping(True)`` (or a ``lambdaUpperBound`` far above 1e5) to
recover from a far initial guess; a kernel reduces, not removes, the pull of
points off the wall (deposits): exclude known anomalies before fitting.

The axis frame's roll about x and its origin's position along x are seen by
no factor here (nor by the joint factors): fix them with
:func:`make_axis_gauge_factor`.

The built-in formulation (:func:`make_axis_fit_factors`) uses a keyframe's
local axis fit instead of its points: ``BetweenFactorPose3(X(k), A(j),
T_base_axis)`` with the fit's information (its sigmas carried to the
measured origin) and ``1/FREE_SIGMA²`` on rx and tx of the axis frame, and the
fitted radius as a prior on ``R(j)``.  Pose3's Logmap mixes rotation into the
translation error (``V(ω)⁻¹ t``), so the free roll and axial position of the
measured ``T_base_axis`` are taken from the current estimate
(:func:`axis_measurement`) and the factors are rebuilt (refreshed) by calling
:func:`make_axis_fit_factors` again with the current values.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial

import gtsam
import numpy as np
from numpy.typing import ArrayLike

from ._common import (
    FREE_SIGMA,
    Kernel,
    check_points,
    check_sigmas,
    cross_rows,
    robust_residual,
    scale_rows,
)

__all__ = [
    "AxisFit",
    "axis_measurement",
    "cylinder_error",
    "make_axis_fit_factors",
    "make_axis_gauge_factor",
    "make_cylinder_factor",
]

_RHO_MIN = 1e-9


def cylinder_error(
    points_base: np.ndarray,
    sigmas: np.ndarray,
    kernel: Kernel,
    kernel_width: float,
    this: gtsam.CustomFactor,
    values: gtsam.Values,
    jacobians: list[np.ndarray] | None,
) -> np.ndarray:
    """Point-to-cylinder distances (N,) m of ``points_base``; fills Jacobians (N,6), (N,6), (N,1)."""
    key_x, key_a, key_r = this.keys()
    M_x = values.atPose3(key_x).matrix()
    M_a = values.atPose3(key_a).matrix()
    radius = float(values.atVector(key_r)[0])
    R_at = M_a[:3, :3].T
    R_ax = R_at @ M_x[:3, :3]
    q = points_base @ R_ax.T + R_at @ (M_x[:3, 3] - M_a[:3, 3])
    rho = np.sqrt(q[:, 1] ** 2 + q[:, 2] ** 2)
    u = (rho - radius) / sigmas
    if kernel == "none":
        psi, dpsi = u, None
    else:
        psi, dpsi = robust_residual(u, kernel, kernel_width)
    if jacobians is not None:
        n = q.shape[0]
        g = np.zeros((n, 3))
        inv_rho = 1.0 / np.maximum(rho, _RHO_MIN)
        g[:, 1] = q[:, 1] * inv_rho
        g[:, 2] = q[:, 2] * inv_rho
        J_x = np.empty((n, 6))
        J_x[:, 3:] = g @ R_ax  # h_i, the wall normal in the base frame
        J_x[:, :3] = cross_rows(points_base, J_x[:, 3:])
        J_a = np.zeros((n, 6))
        J_a[:, 1] = g[:, 2] * q[:, 0]  # g × q, with g_x = 0 and g_y q_z = g_z q_y
        J_a[:, 2] = -g[:, 1] * q[:, 0]
        J_a[:, 3:] = -g
        J_r = -np.ones((n, 1))
        scale_rows(dpsi, J_x, J_a, J_r)
        jacobians[0], jacobians[1], jacobians[2] = J_x, J_a, J_r
    return sigmas * psi


def make_cylinder_factor(
    key_x: int,
    key_a: int,
    key_r: int,
    points_base: ArrayLike,
    sigmas_m: ArrayLike,
    *,
    kernel: Kernel = "none",
    kernel_width: float = 3.0,
) -> gtsam.CustomFactor:
    """One vectorised cylinder factor for the wall points one keyframe saw.

    Parameters
    ----------
    key_x, key_a, key_r : int
        Keys of ``X(k)`` (``T_map_base``), ``A(j)`` (``T_map_axis``), ``R(j)``.
    points_base : array-like, shape (N, 3)
        Wall points in the base frame (m).
    sigmas_m : float or array-like, shape (N,)
        Each point's sigma of its distance to the wall (m).
    kernel, kernel_width
        Per-point robust kernel (``"none"``, ``"huber"``, ``"cauchy"``) and its
        threshold in sigmas.
    """
    p = check_points(points_base, "cylinder points_base")
    sig = check_sigmas(sigmas_m, "cylinder sigmas_m", p.shape[0])
    noise = gtsam.noiseModel.Diagonal.Sigmas(sig)
    func = partial(cylinder_error, p, sig, kernel, kernel_width)
    return gtsam.CustomFactor(noise, [key_x, key_a, key_r], func)


@dataclass(frozen=True, slots=True)
class AxisFit:
    """A keyframe's local cylinder fit, in its base frame.

    ``direction_base`` (3,) the axis direction; ``point_base`` (3,) the axis
    point where the offset sigma applies and the direction and offset errors
    are uncorrelated (the axial centroid of the fitted points), m;
    ``radius_m``; sigmas of the direction (rad, isotropic about the axis), of
    the axis offset perpendicular to it at ``point_base`` (m), of the radius (m).
    The fit's radius–axis correlation is neglected (small for points all round
    the wall).
    """

    direction_base: np.ndarray
    point_base: np.ndarray
    radius_m: float
    sigma_direction_rad: float
    sigma_offset_m: float
    sigma_radius_m: float


def axis_measurement(
    direction_base: ArrayLike, point_base: ArrayLike, T_base_axis_current: gtsam.Pose3
) -> gtsam.Pose3:
    """Measured ``T_base_axis`` with its free roll and axial position from the estimate.

    The rotation is the smallest rotation taking the current axis x to
    ``direction_base`` (sign chosen along the current x) applied to the
    current rotation; the origin is the point of the measured axis nearest the
    current origin.  Then ``meas⁻¹ · current`` is a rotation about an axis ⟂ x
    (so ``Log``'s rx is exactly 0) and a translation ⟂ x (so ``Log``'s tx,
    ``(V(ω)⁻¹ t)_x``, is second order in the residual).
    """
    d = np.asarray(direction_base, dtype=float)
    d = d / np.linalg.norm(d)
    R_cur = T_base_axis_current.rotation().matrix()
    x_cur = R_cur[:, 0]
    if d @ x_cur < 0.0:
        d = -d
    axis = np.cross(x_cur, d)
    angle = np.arctan2(np.linalg.norm(axis), float(x_cur @ d))
    norm = np.linalg.norm(axis)
    rotvec = axis / norm * angle if norm > 1e-15 else np.zeros(3)
    R_meas = gtsam.Rot3.Expmap(rotvec).matrix() @ R_cur
    o = np.asarray(point_base, dtype=float)
    o_cur = T_base_axis_current.translation()
    origin = o + d * float(d @ (o_cur - o))
    return gtsam.Pose3(gtsam.Rot3(R_meas), origin)


def _axis_fit_information(s_c: float, sigma_dir: float, sigma_off: float) -> np.ndarray:
    """6×6 information of ``Log(meas⁻¹ · T_base_axis)`` for a fit centred at axial ``s_c``.

    To first order the estimated axis, in the measured frame, passes through
    ``(s, t_y + s·r_z, t_z − s·r_y)``: offset at the fit centre
    ``(t_y + s_c r_z, t_z − s_c r_y) ~ N(0, σ_off²)`` and direction
    ``(r_z, −r_y) ~ N(0, σ_dir²)``; rx and tx get ``1/FREE_SIGMA²``.
    """
    M = np.zeros((4, 6))
    M[0, [4, 2]] = [1.0 / sigma_off, s_c / sigma_off]
    M[1, [5, 1]] = [1.0 / sigma_off, -s_c / sigma_off]
    M[2, 2] = 1.0 / sigma_dir
    M[3, 1] = -1.0 / sigma_dir
    info = M.T @ M
    info[0, 0] = info[3, 3] = FREE_SIGMA**-2
    return info


def make_axis_fit_factors(
    key_x: int, key_a: int, key_r: int, fit: AxisFit, values: gtsam.Values
) -> list[gtsam.NonlinearFactor]:
    """Built-in formulation of a keyframe's cylinder constraint from its local axis fit.

    Returns ``[BetweenFactorPose3(X, A, T_base_axis), PriorFactorVector(R, [r])]``.
    The Between's information (:func:`_axis_fit_information`) holds the fit's
    direction and offset sigmas carried from ``fit.point_base`` to the measured
    origin, and ``1/FREE_SIGMA²`` on rx and tx; the free components are filled
    from ``values`` (call again with the current values to refresh them).
    """
    s = check_sigmas(
        [fit.sigma_direction_rad, fit.sigma_offset_m, fit.sigma_radius_m], "axis fit sigmas", 3
    )
    T_base_axis = values.atPose3(key_x).between(values.atPose3(key_a))
    measured = axis_measurement(fit.direction_base, fit.point_base, T_base_axis)
    s_c = float(measured.transformTo(np.asarray(fit.point_base, dtype=float))[0])
    info = _axis_fit_information(s_c, s[0], s[1])
    between = gtsam.BetweenFactorPose3(
        key_x, key_a, measured, gtsam.noiseModel.Gaussian.Information(info)
    )
    prior = gtsam.PriorFactorVector(
        key_r, np.array([fit.radius_m]), gtsam.noiseModel.Isotropic.Sigma(1, s[2])
    )
    return [between, prior]


def make_axis_pose_gauge_factor(
    key_x: int,
    key_a: int,
    T_base_axis: gtsam.Pose3,
    sigma_roll_rad: float = 1.0,
    sigma_axial_m: float = 1.0,
) -> gtsam.BetweenFactorPose3:
    """Gauge of an axis frame ``A(j)`` relative to a pose ``X(k)``: its roll (rx) and axial origin (tx).

    ``BetweenFactorPose3(X(k), A(j), T_base_axis)`` with sigmas
    ``[σ_roll, FREE, FREE, σ_axial, FREE, FREE]`` in the axis frame (the
    error is ``Log(T_base_axis⁻¹ · T_map_base⁻¹ · T_map_axis)``, right
    perturbation of ``A(j)``).  Unlike a prior in the map frame
    (:func:`make_axis_gauge_factor`) it moves with the pose: the encoder's
    scale moves every pose by ``δs · d`` along the pipe (``d`` the distance
    travelled), and a map-frame prior on the axial origin resists that with a
    lever arm ``d``, so each new piece anchored the scale where the running
    estimate had it when the piece began.  On the 100 m ``long`` mission that
    made the online scale jump by up to 0.2 % at piece starts and the reported
    poses by up to 80 mm along the pipe.
    """
    s = check_sigmas([sigma_roll_rad, sigma_axial_m], "axis gauge sigmas", 2)
    sigmas = np.array([s[0], FREE_SIGMA, FREE_SIGMA, s[1], FREE_SIGMA, FREE_SIGMA])
    return gtsam.BetweenFactorPose3(
        key_x, key_a, T_base_axis, gtsam.noiseModel.Diagonal.Sigmas(sigmas)
    )


def make_axis_gauge_factor(
    key_a: int,
    T_map_axis: gtsam.Pose3,
    sigma_roll_rad: float = 1.0,
    sigma_axial_m: float = 1.0,
) -> gtsam.PriorFactorPose3:
    """Prior on an axis frame's unobserved roll (rx) and axial origin (tx) only.

    The other four components get :data:`FREE_SIGMA`, so the prior fixes the
    gauge without pulling the fitted axis line.
    """
    s = check_sigmas([sigma_roll_rad, sigma_axial_m], "axis gauge sigmas", 2)
    sigmas = np.array([s[0], FREE_SIGMA, FREE_SIGMA, s[1], FREE_SIGMA, FREE_SIGMA])
    return gtsam.PriorFactorPose3(key_a, T_map_axis, gtsam.noiseModel.Diagonal.Sigmas(sigmas))
