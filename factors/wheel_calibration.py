"""Wheel odometry with its calibration as a variable: scale and travel direction.

Two calibration errors make wheel odometry wrong in proportion to the
distance instead of as a random walk, so no per-step sigma can be honest
over a whole mission: the encoder's scale (effective wheel radius), and the
direction the base actually travels in, which is the base x axis only if
the base frame was mounted square to the wheels (a robot set in the pipe
slightly skewed crabs along the pipe axis).  Both become one variable
``C(0) = c = [s, ψ, θ]``: scale, and the yaw and pitch of the travel direction
in the base frame, ``R_c = Rz(ψ) · Ry(θ)``.

Between keyframes i and j (``T_map_base_i = (R_i, t_i)``), with the wheel
translation ``m`` (3,) of base j in base i at calibration (``(d, 0, 0)`` for a
straight step; along the gyro heading in general), the error (3,) m is

    e = R_iᵀ (t_j − t_i) − s · R_c · m.

Jacobians for right perturbations ``T·Exp([ω, v])`` with ``δ = R_iᵀ (t_j − t_i)``
and ``u = R_c m``:

    ∂e/∂ω_i = [δ]×,  ∂e/∂v_i = −I,  ∂e/∂ω_j = 0,  ∂e/∂v_j = R_iᵀ R_j,
    ∂e/∂s = −u,  ∂e/∂ψ = −s · (e_z × u),  ∂e/∂θ = −s · Rz(ψ) (e_y × Ry(θ) m).

At ``c = (1, 0, 0)`` it is :mod:`pipeslam.factors.encoder`'s error.  The
calibration is observable only through what else constrains the positions
(the pipe wall across the axis, features along it); elsewhere its prior
(:func:`make_calibration_prior`) keeps it at the nominal values.
"""

from __future__ import annotations

from functools import partial

import gtsam
import numpy as np
from numpy.typing import ArrayLike

from pipeslam.errors import InputError
from pipeslam.geometry import skew

from ._common import Kernel, diagonal_noise, pose_rt, with_kernel

__all__ = ["calibrated_encoder_error", "make_calibrated_encoder_factor", "make_calibration_prior", "travel_rotation"]

_E_Y = np.array([0.0, 1.0, 0.0])
_E_Z = np.array([0.0, 0.0, 1.0])


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _ry(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def travel_rotation(yaw_rad: float, pitch_rad: float) -> np.ndarray:
    """``R_c = Rz(ψ) · Ry(θ)``: the wheels' travel direction ``R_c e_x`` in the base frame."""
    return _rz(yaw_rad) @ _ry(pitch_rad)


def calibrated_encoder_error(
    m: np.ndarray, this: gtsam.CustomFactor, values: gtsam.Values, jacobians: list[np.ndarray] | None
) -> np.ndarray:
    """Error ``R_iᵀ (t_j − t_i) − s R_c m`` (3,) m; fills Jacobians (3, 6), (3, 6), (3, 3)."""
    key_i, key_j, key_c = this.keys()
    R_i, t_i = pose_rt(values, key_i)
    R_j, t_j = pose_rt(values, key_j)
    s, yaw, pitch = (float(x) for x in values.atVector(key_c))
    Rz, Ry = _rz(yaw), _ry(pitch)
    u = Rz @ (Ry @ m)
    delta = R_i.T @ (t_j - t_i)
    if jacobians is not None:
        jacobians[0] = np.hstack([skew(delta), -np.eye(3)])
        jacobians[1] = np.hstack([np.zeros((3, 3)), R_i.T @ R_j])
        jacobians[2] = np.column_stack([-u, -s * np.cross(_E_Z, u), -s * (Rz @ np.cross(_E_Y, Ry @ m))])
    return delta - s * u


def make_calibrated_encoder_factor(
    key_i: int,
    key_j: int,
    key_c: int,
    t_meas: ArrayLike,
    sigmas_m: ArrayLike,
    *,
    kernel: Kernel = "cauchy",
    kernel_width: float = 2.0,
) -> gtsam.CustomFactor:
    """Encoder factor between ``X(i)`` and ``X(j)`` through the calibration ``C(0)``.

    Parameters
    ----------
    key_i, key_j, key_c : int
        ``T_map_base`` of keyframes i (before) and j, and the calibration ``[s, ψ, θ]``.
    t_meas : array-like, shape (3,)
        Wheel translation of base j in base i (m) at nominal calibration.
    sigmas_m : array-like, shape (3,)
        ``(σ_along, σ_lateral, σ_vertical)`` of the step's random error (m).
    kernel, kernel_width
        Robust kernel and its threshold in sigmas (a slip is an outlier).
    """
    m = np.asarray(t_meas, dtype=float)
    if m.shape != (3,) or not np.all(np.isfinite(m)):
        raise InputError(f"encoder t_meas must be a finite (3,) translation, got shape {m.shape}")
    noise = with_kernel(diagonal_noise(sigmas_m, "encoder sigmas_m", 3), kernel, kernel_width)
    return gtsam.CustomFactor(noise, [key_i, key_j, key_c], partial(calibrated_encoder_error, m))


def make_calibration_prior(key_c: int, sigma_scale: float, sigma_direction_rad: float) -> gtsam.PriorFactorVector:
    """Prior ``c = (1, 0, 0) ± (σ_s, σ_dir, σ_dir)``: the wheels as calibrated, within their stated accuracy."""
    sigmas = np.array([sigma_scale, sigma_direction_rad, sigma_direction_rad])
    return gtsam.PriorFactorVector(key_c, np.array([1.0, 0.0, 0.0]), gtsam.noiseModel.Diagonal.Sigmas(sigmas))
