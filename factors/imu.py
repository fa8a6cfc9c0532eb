"""IMU factors: gravity direction (attitude) and gyro relative rotation.

Both are built-in GTSAM factors, so they cost no Python call when linearized:

* Attitude: ``AttitudeFactorPose3`` (``Pose3AttitudeFactor`` of older GTSAM)
  on ``X(k) = T_map_base``, with reference ``n = (0, 0, 1)`` (map z up along
  gravity) and the up direction ``b`` measured in the base frame.  Error (2,)
  rad: ``n.error(R_map_base · b)``, the tangent-plane difference of the two unit
  vectors (norm ``sin`` of the tilt between them); yaw is left free.
* Gyro: ``BetweenFactorPose3(X(i), X(j), Pose3(ΔR, t_fill))`` with sigmas
  ``σ_rot`` on rotation and :data:`FREE_SIGMA` on translation.  Pose3's Logmap
  has rotation part ``Log(ΔRᵀ R_iᵀ R_j)`` whatever the translation, so the
  rotation rows are exact; the translation rows carry information 1e-12 and
  ``t_fill`` (the current estimate of ``R_iᵀ (t_j − t_i)`` when ``values`` is
  given) only keeps their residual small.  No custom rotation factor is needed.
"""

from __future__ import annotations

import gtsam
import numpy as np
from numpy.typing import ArrayLike

from pipeslam.errors import InputError
from pipeslam.geometry import matrix_from_quaternion

from ._common import FREE_SIGMA, check_sigmas

__all__ = [
    "make_attitude_factor",
    "make_gyro_factor",
    "up_in_base_from_accel",
    "up_in_base_from_orientation",
]

_UP_MAP = np.array([0.0, 0.0, 1.0])


def _unit(v: ArrayLike, name: str) -> np.ndarray:
    u = np.asarray(v, dtype=float)
    if u.shape != (3,):
        raise InputError(f"{name} must have shape (3,), got {u.shape}")
    norm = float(np.linalg.norm(u))
    if not np.isfinite(norm) or norm < 1e-9:
        raise InputError(f"{name} must be a finite non-zero vector, got {u.tolist()}")
    return u / norm


def up_in_base_from_orientation(q_world_imu_xyzw: ArrayLike, R_base_imu: ArrayLike) -> np.ndarray:
    """Up direction (3,) in the base frame from an IMU orientation.

    ``q_world_imu_xyzw`` is the IMU frame in a gravity-aligned world frame (z
    up); ``up_base = R_base_imu · R_world_imuᵀ · (0, 0, 1)``.
    """
    R_wi = matrix_from_quaternion(q_world_imu_xyzw)
    return np.asarray(R_base_imu, dtype=float) @ (R_wi.T @ _UP_MAP)


def up_in_base_from_accel(accel_imu: ArrayLike, R_base_imu: ArrayLike) -> np.ndarray:
    """Up direction (3,) in the base frame from a still accelerometer's specific force (m/s²).

    A still IMU measures ``+g`` along its up axis, so ``up_base = R_base_imu · a / ‖a‖``.
    """
    return np.asarray(R_base_imu, dtype=float) @ _unit(accel_imu, "accel_imu")


def make_attitude_factor(
    key: int, up_base: ArrayLike, sigma_rad: float
) -> gtsam.AttitudeFactorPose3:
    """Built-in ``AttitudeFactorPose3`` tying ``X(k)``'s up direction to the measured ``up_base``.

    Parameters
    ----------
    key : int
        Key of the ``T_map_base`` pose.
    up_base : array-like, shape (3,)
        Gravity-up direction measured in the base frame (any norm).
    sigma_rad : float
        Sigma of the tilt error (rad), isotropic over the 2-D error.
    """
    sigma = check_sigmas(sigma_rad, "attitude sigma_rad", 2)
    return gtsam.AttitudeFactorPose3(
        key,
        gtsam.Unit3(_UP_MAP),
        gtsam.noiseModel.Diagonal.Sigmas(sigma),
        gtsam.Unit3(_unit(up_base, "up_base")),
    )


def make_gyro_factor(
    key_i: int,
    key_j: int,
    delta_R: ArrayLike,
    sigma_rad: ArrayLike,
    values: gtsam.Values | None = None,
    *,
    heading_sigma_rad: float = 0.0,
    up_base: ArrayLike | None = None,
) -> gtsam.BetweenFactorPose3:
    """Built-in rotation-only factor ``R_iᵀ R_j = ΔR`` from the integrated gyro.

    Parameters
    ----------
    key_i, key_j : int
        Keys of the ``T_map_base`` poses.
    delta_R : array-like, shape (3, 3)
        Integrated gyro rotation of base j in base i.
    sigma_rad : float or array-like, shape (3,)
        Rotation sigmas (rad) of the tangent ``Log(ΔRᵀ R_iᵀ R_j)`` (frame j).
    values : gtsam.Values, optional
        Current estimate; fills the free measured translation with
        ``R_iᵀ (t_j − t_i)`` (zero otherwise).
    heading_sigma_rad : float
        σ (rad) of an orientation filter's heading drift over the step: a turn
        ``δψ`` about the map's vertical between the two samples makes the measured
        ``ΔR = R_iᵀ Rz(δψ) R_j = R_iᵀ R_j · Exp(δψ · R_jᵀ e_z)``, so the tangent's
        covariance gains ``σ_ψ² u uᵀ`` with ``u = R_jᵀ e_z``.
    up_base : array-like, shape (3,), optional
        ``u``: the map's vertical in base j (any norm); required with a heading σ.
    """
    dR = np.asarray(delta_R, dtype=float)
    if dR.shape != (3, 3):
        raise InputError(f"gyro delta_R must be a 3x3 rotation, got shape {dR.shape}")
    s_r = check_sigmas(sigma_rad, "gyro sigma_rad", 3)
    t_fill = np.zeros(3)
    if values is not None:
        t_fill = values.atPose3(key_i).between(values.atPose3(key_j)).translation()
    measured = gtsam.Pose3(gtsam.Rot3(dR), t_fill)
    if heading_sigma_rad <= 0.0:
        noise = gtsam.noiseModel.Diagonal.Sigmas(np.concatenate([s_r, np.full(3, FREE_SIGMA)]))
        return gtsam.BetweenFactorPose3(key_i, key_j, measured, noise)
    if up_base is None:
        raise InputError("gyro heading_sigma_rad needs up_base, the vertical in base j")
    u = _unit(up_base, "up_base")
    information = np.zeros((6, 6))
    information[:3, :3] = np.linalg.inv(np.diag(s_r**2) + heading_sigma_rad**2 * np.outer(u, u))
    information[3:, 3:] = np.eye(3) / FREE_SIGMA**2
    return gtsam.BetweenFactorPose3(key_i, key_j, measured, gtsam.noiseModel.Gaussian.Information(information))
