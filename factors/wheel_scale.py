"""Wheel odometry with an unknown scale: the encoder's calibration error as a variable.

A wheel's effective radius differs from its calibration (tyre wear, load,
slip on a wet invert), so the distance error grows in proportion to the
distance, not as a random walk.  Modelling it as one variable ``s`` shared
by every step keeps the along-track covariance honest over long missions
and lets the features the LiDAR sees (joints, an open end) calibrate it.

Between keyframes i and j (``T_map_base_i = (R_i, t_i)``), with the
preintegrated wheel translation ``m`` (3,) of base j in base i (``(d, 0, 0)``
for a straight step; along the gyro heading in general), the error (3,) m is

    e = R_iᵀ (t_j − t_i) − s · m.

Jacobians for right perturbations ``T·Exp([ω, v])`` with ``δ = R_iᵀ (t_j − t_i)``:

    ∂e/∂ω_i = [δ]×,  ∂e/∂v_i = −I,  ∂e/∂ω_j = 0,  ∂e/∂v_j = R_iᵀ R_j,  ∂e/∂s = −m.

It is :mod:`pipeslam.factors.encoder`'s error with the scale made explicit
(at ``s = 1`` the two agree), under the same robust kernel for slips.
"""

from __future__ import annotations

from functools import partial

import gtsam
import numpy as np
from numpy.typing import ArrayLike

from pipeslam.errors import InputError
from pipeslam.geometry import skew

from ._common import Kernel, diagonal_noise, pose_rt, with_kernel

__all__ = ["make_scale_prior", "make_scaled_encoder_factor", "scaled_encoder_error"]


def scaled_encoder_error(
    m: np.ndarray, this: gtsam.CustomFactor, values: gtsam.Values, jacobians: list[np.ndarray] | None
) -> np.ndarray:
    """Error ``R_iᵀ (t_j − t_i) − s·m`` (3,) m; fills Jacobians (3, 6), (3, 6), (3, 1)."""
    key_i, key_j, key_s = this.keys()
    R_i, t_i = pose_rt(values, key_i)
    R_j, t_j = pose_rt(values, key_j)
    s = float(values.atVector(key_s)[0])
    delta = R_i.T @ (t_j - t_i)
    if jacobians is not None:
        jacobians[0] = np.hstack([skew(delta), -np.eye(3)])
        jacobians[1] = np.hstack([np.zeros((3, 3)), R_i.T @ R_j])
        jacobians[2] = -m.reshape(3, 1)
    return delta - s * m


def make_scaled_encoder_factor(
    key_i: int,
    key_j: int,
    key_s: int,
    t_meas: ArrayLike,
    sigmas_m: ArrayLike,
    *,
    kernel: Kernel = "cauchy",
    kernel_width: float = 2.0,
) -> gtsam.CustomFactor:
    """Encoder factor between ``X(i)`` and ``X(j)`` scaled by ``S``.

    Parameters
    ----------
    key_i, key_j, key_s : int
        ``T_map_base`` of keyframes i (before) and j, and the scale ``S(0)``.
    t_meas : array-like, shape (3,)
        Preintegrated wheel translation of base j in base i (m), at scale 1.
    sigmas_m : array-like, shape (3,)
        ``(σ_along, σ_lateral, σ_vertical)`` of the step's random error (m).
    kernel, kernel_width
        Robust kernel and its threshold in sigmas.
    """
    m = np.asarray(t_meas, dtype=float)
    if m.shape != (3,) or not np.all(np.isfinite(m)):
        raise InputError(f"encoder t_meas must be a finite (3,) translation, got shape {m.shape}")
    noise = with_kernel(diagonal_noise(sigmas_m, "encoder sigmas_m", 3), kernel, kernel_width)
    return gtsam.CustomFactor(noise, [key_i, key_j, key_s], partial(scaled_encoder_error, m))


def make_scale_prior(key_s: int, sigma_rel: float) -> gtsam.PriorFactorVector:
    """Prior ``s = 1 ± sigma_rel``: the encoder is as calibrated, within its stated accuracy."""
    return gtsam.PriorFactorVector(key_s, np.array([1.0]), gtsam.noiseModel.Isotropic.Sigma(1, sigma_rel))
