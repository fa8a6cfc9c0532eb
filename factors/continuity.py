"""Continuity of consecutive pipe pieces: joints and bends.

Axis frames ``A(j) = (R_1, o_1)`` and ``A(j+1) = (R_2, o_2)`` (x along the
axis, ``d = R e_x``); right perturbations ``T·Exp([φ, u])``.

**Joint** (A(j+1)'s origin placed at the joint): its origin lies on A(j)'s
axis and the deflection is small.  With ``w = R_1ᵀ R_2 e_x`` (A(j+1)'s
direction in A(j)) and ``q = R_1ᵀ (o_2 − o_1)``, the error (4,) is
``[w_y, w_z, q_y, q_z]`` (sines of the deflection, metres of offset), sigmas
``[σ_defl, σ_defl, σ_off, σ_off]``; σ_defl is weak so a deflected joint shows
its angle.  Jacobians:

    ∂w/∂φ_1 = [w]×,  ∂w/∂φ_2 = −R_1ᵀ R_2 [e_x]×,  ∂q/∂φ_1 = [q]×,
    ∂q/∂u_1 = −I,    ∂q/∂u_2 = R_1ᵀ R_2.

The built-in equivalent is ``BetweenFactorPose3(A(j), A(j+1), T_meas)`` with
sigmas ``[FREE, σ_defl, σ_defl, FREE, σ_off, σ_off]``, ``T_meas`` the current
relative roll (twist about x) and axial offset (:func:`joint_measurement`).

**Bend** (radius and angle free): the two straight axes are coplanar.  The
signed line distance ``n·(o_2 − o_1)``, ``n = c/‖c‖``, ``c = d_1 × d_2``, has
derivatives growing like 1/sin θ as the angle θ → 0, so the error is

    e = c·(o_2 − o_1) / √(‖c‖² + ε²)

(ε = sin of ``eps_angle_rad``, default 1°): the line distance for θ ≫ ε,
smoothly 0 for parallel axes (always coplanar), bounded derivatives.
:func:`bend_geometry` gives the bend angle and radius from two fitted axes.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial

import gtsam
import numpy as np

from pipeslam.errors import EstimationError
from pipeslam.geometry import skew

from ._common import FREE_SIGMA, check_sigmas, cross_rows, pose_rt

__all__ = [
    "BendGeometry",
    "bend_error",
    "bend_geometry",
    "joint_error",
    "joint_measurement",
    "make_bend_factor",
    "make_joint_between_factor",
    "make_joint_factor",
]

_EX = np.array([1.0, 0.0, 0.0])
_SKEW_EX = skew(_EX)


def joint_error(
    this: gtsam.CustomFactor, values: gtsam.Values, jacobians: list[np.ndarray] | None
) -> np.ndarray:
    """Joint error ``[w_y, w_z, q_y, q_z]`` (4,); fills Jacobians (4, 6) for A(j), A(j+1)."""
    key_1, key_2 = this.keys()
    R_1, o_1 = pose_rt(values, key_1)
    R_2, o_2 = pose_rt(values, key_2)
    R_12 = R_1.T @ R_2
    w = R_12[:, 0]
    q = R_1.T @ (o_2 - o_1)
    if jacobians is not None:
        J1 = np.zeros((4, 6))
        J1[:2, :3] = skew(w)[1:]
        J1[2:, :3] = skew(q)[1:]
        J1[2:, 3:] = -np.eye(3)[1:]
        J2 = np.zeros((4, 6))
        J2[:2, :3] = -(R_12 @ _SKEW_EX)[1:]
        J2[2:, 3:] = R_12[1:]
        jacobians[0], jacobians[1] = J1, J2
    return np.array([w[1], w[2], q[1], q[2]])


def make_joint_factor(
    key_1: int, key_2: int, sigma_deflection_rad: float, sigma_offset_m: float
) -> gtsam.CustomFactor:
    """Custom joint factor between axis frames ``A(j)`` and ``A(j+1)`` (see module doc)."""
    s = check_sigmas([sigma_deflection_rad, sigma_offset_m], "joint sigmas", 2)
    noise = gtsam.noiseModel.Diagonal.Sigmas(np.array([s[0], s[0], s[1], s[1]]))
    return gtsam.CustomFactor(noise, [key_1, key_2], joint_error)


def joint_measurement(T_1_2_current: gtsam.Pose3) -> gtsam.Pose3:
    """Measured ``T_axis1_axis2`` of a straight joint with the free roll and axial offset filled.

    Rotation: the twist about x of the current relative rotation (swing-twist
    split); translation ``(t_x, 0, 0)`` of the current one.  Then
    ``meas⁻¹ · current`` rotates about an axis ⟂ x (``Log``'s rx exactly 0) and
    translates ⟂ x (``Log``'s tx second order in the residual).
    """
    R = T_1_2_current.rotation().matrix()
    roll = np.arctan2(R[2, 1] - R[1, 2], R[1, 1] + R[2, 2])
    t = T_1_2_current.translation()
    return gtsam.Pose3(gtsam.Rot3.Rx(roll), np.array([t[0], 0.0, 0.0]))


def make_joint_between_factor(
    key_1: int,
    key_2: int,
    sigma_deflection_rad: float,
    sigma_offset_m: float,
    values: gtsam.Values,
) -> gtsam.BetweenFactorPose3:
    """Built-in joint factor: ``BetweenFactorPose3`` with free rx and tx, filled from ``values``."""
    s = check_sigmas([sigma_deflection_rad, sigma_offset_m], "joint sigmas", 2)
    measured = joint_measurement(values.atPose3(key_1).between(values.atPose3(key_2)))
    sigmas = np.array([FREE_SIGMA, s[0], s[0], FREE_SIGMA, s[1], s[1]])
    return gtsam.BetweenFactorPose3(
        key_1, key_2, measured, gtsam.noiseModel.Diagonal.Sigmas(sigmas)
    )


def bend_error(
    eps: float, this: gtsam.CustomFactor, values: gtsam.Values, jacobians: list[np.ndarray] | None
) -> np.ndarray:
    """Regularised line distance ``c·Δ/√(‖c‖²+ε²)`` (1,) m; fills Jacobians (1, 6)."""
    key_1, key_2 = this.keys()
    R_1, o_1 = pose_rt(values, key_1)
    R_2, o_2 = pose_rt(values, key_2)
    d_1, d_2 = R_1[:, 0], R_2[:, 0]
    c = cross_rows(d_1, d_2)
    delta = o_2 - o_1
    m = np.sqrt(c @ c + eps**2)
    s = c @ delta
    if jacobians is not None:
        de_dc = delta / m - s * c / m**3
        dc_dphi1 = skew(d_2) @ R_1 @ _SKEW_EX
        dc_dphi2 = -skew(d_1) @ R_2 @ _SKEW_EX
        jacobians[0] = np.concatenate([de_dc @ dc_dphi1, -(c @ R_1) / m])[None, :]
        jacobians[1] = np.concatenate([de_dc @ dc_dphi2, (c @ R_2) / m])[None, :]
    return np.array([s / m])


def make_bend_factor(
    key_1: int, key_2: int, sigma_m: float, *, eps_angle_rad: float = np.radians(1.0)
) -> gtsam.CustomFactor:
    """Coplanarity factor of the straight axes ``A(j)`` and ``A(j+2)`` either side of a bend."""
    s = check_sigmas(sigma_m, "bend sigma_m", 1)
    eps = float(np.sin(check_sigmas(eps_angle_rad, "bend eps_angle_rad", 1)[0]))
    return gtsam.CustomFactor(
        gtsam.noiseModel.Diagonal.Sigmas(s), [key_1, key_2], partial(bend_error, eps)
    )


@dataclass(frozen=True, slots=True)
class BendGeometry:
    """A circular bend between two straight axes (map frame, metres, radians).

    ``angle_rad`` between the directions; ``radius_m`` of the arc tangent to
    both axes; ``arc_length_m = radius_m·angle_rad``; ``tangent_lengths_m``
    (2,) from each straight's end to the apex; ``line_distance_m`` the
    shortest distance between the two axis lines (0 when coplanar);
    ``apex_map`` (3,) the midpoint of their closest points.
    """

    angle_rad: float
    radius_m: float
    arc_length_m: float
    tangent_lengths_m: np.ndarray
    line_distance_m: float
    apex_map: np.ndarray


def bend_geometry(
    T_map_axis1: gtsam.Pose3,
    T_map_axis2: gtsam.Pose3,
    end1_axial_m: float,
    start2_axial_m: float,
    *,
    min_angle_rad: float = np.radians(0.5),
) -> BendGeometry:
    """Bend angle and radius from the two fitted straight axes either side of it.

    Parameters
    ----------
    T_map_axis1, T_map_axis2 : gtsam.Pose3
        Axis frames of the straights before and after the bend (x along travel).
    end1_axial_m : float
        Where straight 1 ends, as the x coordinate in axis frame 1 (m);
        with the frame's origin at the piece start this is the chainage
        from the piece start.
    start2_axial_m : float
        Where straight 2 starts, as the x coordinate in axis frame 2 (m).

    Notes
    -----
    With ``a``, ``b`` the axial coordinates of the closest points of the two
    lines, the tangent lengths are ``L_1 = a − end1``, ``L_2 = start2 − b``,
    and the arc tangent to both lines has ``R = mean(L)/tan(θ/2)``.
    """
    R_1, o_1 = T_map_axis1.rotation().matrix(), T_map_axis1.translation()
    R_2, o_2 = T_map_axis2.rotation().matrix(), T_map_axis2.translation()
    d_1, d_2 = R_1[:, 0], R_2[:, 0]
    cos_t = float(np.clip(d_1 @ d_2, -1.0, 1.0))
    angle = float(np.arctan2(np.linalg.norm(np.cross(d_1, d_2)), cos_t))
    if angle < min_angle_rad:
        raise EstimationError(
            f"bend axes are parallel within {np.degrees(angle):.2f} deg: no bend to measure"
        )
    w0 = o_1 - o_2
    dd, e1, e2 = d_1 @ d_2, d_1 @ w0, d_2 @ w0
    denom = 1.0 - dd**2
    a = (dd * e2 - e1) / denom
    b = (e2 - dd * e1) / denom
    p_1, p_2 = o_1 + a * d_1, o_2 + b * d_2
    tangents = np.array([a - end1_axial_m, start2_axial_m - b])
    if np.any(tangents <= 0.0):
        raise EstimationError(
            f"bend straights run past their apex (tangent lengths {tangents.round(3).tolist()} m)"
        )
    radius = float(tangents.mean() / np.tan(0.5 * angle))
    return BendGeometry(
        angle_rad=angle,
        radius_m=radius,
        arc_length_m=radius * angle,
        tangent_lengths_m=tangents,
        line_distance_m=float(np.linalg.norm(p_1 - p_2)),
        apex_map=0.5 * (p_1 + p_2),
    )
