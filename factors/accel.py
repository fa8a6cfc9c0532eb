"""Accelerometer gravity factor: a keyframe's up direction from the mean specific force, with a bias.

An AHRS's orientation output (what :mod:`pipeslam.factors.imu`'s attitude
factor uses) is smooth but its roll and pitch drift over minutes; the
accelerometer's gravity direction does not drift, but carries a constant
bias and is noisy.  Over a keyframe's interval the mean specific force,
with the base's own acceleration taken out (from the wheel-inertial velocity,
:mod:`pipeslam.estimation.gravity`) and divided by standard gravity, is

    m = R_map_baseᵀ ẑ + b + n,

with ``b`` = the accelerometer's bias over g in the base frame, a size-3
vector value ``G(0)`` shared by the whole mission (the IMU is rigid on the
base), and ``n`` white noise.  The error (3,) is

    e = Rᵀ ẑ + b − m.

Its component along ``Rᵀ ẑ`` measures ``b``'s (and local gravity's) part
along up, to first order independent of the tilt; the two others the tilt.

Jacobians, right perturbation ``R·Exp(ω)`` of ``X(k)`` (tangent ``[ω, v]``)
and additive ``b``: ``Exp(−ω) Rᵀ ẑ ≈ p + p × ω`` with ``p = Rᵀ ẑ``, so

    ∂e/∂[ω, v] = [[p]×, 0],     ∂e/∂b = I.

No built-in GTSAM factor ties an attitude to a bias variable; this is one
Python factor per keyframe (≈ 35 µs a linearization, benchmarks/factors.py).
"""

from __future__ import annotations

from functools import partial

import gtsam
import numpy as np
from numpy.typing import ArrayLike

from pipeslam.errors import InputError
from pipeslam.geometry import skew

from ._common import check_sigmas

__all__ = ["accel_gravity_error", "make_accel_bias_prior", "make_accel_gravity_factor"]

_UP_MAP = np.array([0.0, 0.0, 1.0])


def accel_gravity_error(
    m: np.ndarray,
    this: gtsam.CustomFactor,
    values: gtsam.Values,
    jacobians: list[np.ndarray] | None,
) -> np.ndarray:
    """Error ``Rᵀ ẑ + b − m`` (3,) of X(k)'s up direction against the accelerometer; Jacobians (3, 6), (3, 3)."""
    key_x, key_b = this.keys()
    R = values.atPose3(key_x).rotation().matrix()
    p = R[2, :]  # Rᵀ ẑ: the map's up in the base frame
    if jacobians is not None:
        jacobians[0] = np.hstack([skew(p), np.zeros((3, 3))])
        jacobians[1] = np.eye(3)
    return p + np.asarray(values.atVector(key_b), dtype=float) - m


def make_accel_gravity_factor(
    key_pose: int, key_bias: int, specific_force_over_g: ArrayLike, sigma: float
) -> gtsam.CustomFactor:
    """The keyframe's mean specific force over g, ``m`` (3,) in the base frame, on ``X(k)`` and ``G(0)``.

    Parameters
    ----------
    key_pose, key_bias : int
        Keys of ``T_map_base`` (Pose3) and of the accelerometer bias over g (3-vector).
    specific_force_over_g : array-like, shape (3,)
        Mean specific force over the keyframe's interval, the base's own
        acceleration removed, divided by standard gravity (about unit length).
    sigma : float
        1σ of each component (dimensionless; ≈ the tilt error in rad).
    """
    m = np.asarray(specific_force_over_g, dtype=float)
    if m.shape != (3,) or not np.all(np.isfinite(m)) or not 0.5 < float(np.linalg.norm(m)) < 1.5:
        raise InputError(
            f"specific force over g must be a finite (3,) vector near unit length, got {m.tolist()}"
        )
    noise = gtsam.noiseModel.Isotropic.Sigma(3, float(check_sigmas(sigma, "accel sigma", 1)[0]))
    return gtsam.CustomFactor(noise, [key_pose, key_bias], partial(accel_gravity_error, m))


def make_accel_bias_prior(key_bias: int, sigma_over_g: float) -> gtsam.PriorFactorVector:
    """Zero-mean prior on the accelerometer bias over g (built-in), 1σ ``sigma_over_g`` per axis."""
    noise = gtsam.noiseModel.Isotropic.Sigma(3, float(check_sigmas(sigma_over_g, "accel bias sigma", 1)[0]))
    return gtsam.PriorFactorVector(key_bias, np.zeros(3), noise)
