"""Wheel-encoder factor: the base's displacement between two keyframes.

Between keyframes i and j (poses ``T_map_base_i = (R_i, t_i)``, ``T_map_base_j``)
the wheel odometry measures the translation of base j in base i's frame,
``t_meas`` (3,) m: by default ``(d, 0, 0)`` with d the wheel distance along x
(non-holonomic: no lateral or vertical slide), or a translation the caller
preintegrated along the gyro heading.  The error (3,) m, in base i's frame, is

    e = R_iᵀ (t_j − t_i) − t_meas,

each component with its own sigma ``(σ_along, σ_lateral, σ_vertical)`` and a
robust kernel so a wheel slip shows as an outlier instead of bending the
trajectory.  The default is Cauchy of width 2σ: it redescends, so a 15 cm slip
against σ = 5 mm (30σ) keeps weight 1/(1 + 15²) ≈ 0.004, where Huber (convex, the
safer choice from a poor initial guess) still lets it pull with a bounded force.

Jacobians for right perturbations ``T·Exp([ω, v])`` (tangent order
``[rx ry rz tx ty tz]``), with ``δ = R_iᵀ (t_j − t_i)``:

    ∂e/∂ω_i = [δ]×,  ∂e/∂v_i = −I,  ∂e/∂ω_j = 0,  ∂e/∂v_j = R_iᵀ R_j.

The built-in formulation (:func:`make_encoder_between_factor`) is a
``BetweenFactorPose3`` with the gyro's relative rotation ``ΔR`` as measured
rotation and ``t_meas`` as measured translation.  Its translation error lives
in the measured frame j, ``ΔRᵀ (δ − t_meas)`` (to first order), so its
translation covariance is the rotated ``ΔRᵀ Σ_t ΔR``; it then equals this
factor plus a gyro rotation factor when the rotation residual is small.
"""

from __future__ import annotations

from functools import partial

import gtsam
import numpy as np
from numpy.typing import ArrayLike

from pipeslam.errors import InputError
from pipeslam.geometry import skew

from ._common import Kernel, check_sigmas, diagonal_noise, pose_rt, with_kernel

__all__ = [
    "encoder_error",
    "make_encoder_between_factor",
    "make_encoder_factor",
]


def encoder_error(
    t_meas: np.ndarray,
    this: gtsam.CustomFactor,
    values: gtsam.Values,
    jacobians: list[np.ndarray] | None,
) -> np.ndarray:
    """Error ``R_iᵀ (t_j − t_i) − t_meas`` (3,) m of the encoder factor; fills Jacobians (3, 6)."""
    key_i, key_j = this.keys()
    R_i, t_i = pose_rt(values, key_i)
    R_j, t_j = pose_rt(values, key_j)
    delta = R_i.T @ (t_j - t_i)
    if jacobians is not None:
        jacobians[0] = np.hstack([skew(delta), -np.eye(3)])
        jacobians[1] = np.hstack([np.zeros((3, 3)), R_i.T @ R_j])
    return delta - t_meas


def _translation(distance_m: float, t_meas: ArrayLike | None) -> np.ndarray:
    if t_meas is None:
        return np.array([float(distance_m), 0.0, 0.0])
    t = np.asarray(t_meas, dtype=float)
    if t.shape != (3,) or not np.all(np.isfinite(t)):
        raise InputError(f"encoder t_meas must be a finite (3,) translation, got shape {t.shape}")
    return t


def make_encoder_factor(
    key_i: int,
    key_j: int,
    distance_m: float,
    sigmas_m: ArrayLike,
    *,
    t_meas: ArrayLike | None = None,
    kernel: Kernel = "cauchy",
    kernel_width: float = 2.0,
) -> gtsam.CustomFactor:
    """Encoder factor between ``X(i)`` and ``X(j)``.

    Parameters
    ----------
    key_i, key_j : int
        Keys of the two ``T_map_base`` poses, i before j.
    distance_m : float
        Wheel distance travelled from i to j (m, signed); the measurement is
        ``(distance_m, 0, 0)`` in base i unless ``t_meas`` is given.
    sigmas_m : array-like, shape (3,)
        ``(σ_along, σ_lateral, σ_vertical)`` in metres, in base i's frame.
    t_meas : array-like, shape (3,), optional
        A preintegrated translation of base j in base i (m), replacing
        ``(distance_m, 0, 0)``.
    kernel, kernel_width
        Robust kernel (``"cauchy"``, ``"huber"`` or ``"none"``) and its
        threshold in sigmas (weight of the whole 3-vector, by its whitened norm).
    """
    noise = with_kernel(diagonal_noise(sigmas_m, "encoder sigmas_m", 3), kernel, kernel_width)
    return gtsam.CustomFactor(
        noise, [key_i, key_j], partial(encoder_error, _translation(distance_m, t_meas))
    )


def make_encoder_between_factor(
    key_i: int,
    key_j: int,
    distance_m: float,
    sigmas_m: ArrayLike,
    delta_R: ArrayLike,
    sigma_rot_rad: ArrayLike,
    *,
    t_meas: ArrayLike | None = None,
    kernel: Kernel = "cauchy",
    kernel_width: float = 2.0,
) -> gtsam.BetweenFactorPose3:
    """Built-in encoder + gyro factor: ``BetweenFactorPose3`` with measured ``(ΔR, t_meas)``.

    ``delta_R`` (3, 3) is the gyro's ``R_iᵀ R_j``; ``sigma_rot_rad`` (3,) or
    scalar its sigmas (rad).  The translation covariance ``diag(sigmas_m)²``
    (base i) is rotated into the measured frame j as ``ΔRᵀ Σ_t ΔR``.
    """
    dR = np.asarray(delta_R, dtype=float)
    if dR.shape != (3, 3):
        raise InputError(f"encoder delta_R must be a 3x3 rotation, got shape {dR.shape}")
    s_t = check_sigmas(sigmas_m, "encoder sigmas_m", 3)
    s_r = check_sigmas(sigma_rot_rad, "encoder sigma_rot_rad", 3)
    cov = np.zeros((6, 6))
    cov[:3, :3] = np.diag(s_r**2)
    cov[3:, 3:] = dR.T @ np.diag(s_t**2) @ dR
    noise = with_kernel(gtsam.noiseModel.Gaussian.Covariance(cov), kernel, kernel_width)
    measured = gtsam.Pose3(gtsam.Rot3(dR), _translation(distance_m, t_meas))
    return gtsam.BetweenFactorPose3(key_i, key_j, measured, noise)
