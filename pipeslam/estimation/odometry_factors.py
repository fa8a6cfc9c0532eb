"""A keyframe's proprioceptive factors: first-pose prior, wheel-inertial odometry, IMU attitude.

Poses are ``T_map_base`` (``X(k)``); the map frame is the dead reckoning's,
fixed at the first encoder sample. Between consecutive keyframes the dead
reckoning's relative pose ``T_rel = T_pred(k-1)⁻¹ · T_pred(k)`` gives

* the encoder's translation along the IMU heading, scaled by the encoder's
  unknown calibration ``C(0)`` = [scale, travel yaw, travel pitch]
  (:mod:`pipeslam.factors.wheel_calibration`, robust kernel
  ``estimator.encoder_kernel`` so a slip becomes an outlier), with σ along the
  travel ``encoder_sigma_rel · s + encoder_sigma_floor_m`` and across it
  ``nonholonomic_sigma_rel · s + encoder_sigma_floor_m`` over the step ``s`` (m);
* the IMU's relative rotation ``T_rel[:3, :3]`` with σ
  ``gyro_sigma_rad_per_m · s + gyro_sigma_floor_rad``
  (:func:`pipeslam.factors.imu.make_gyro_factor`), widened about the vertical by the
  orientation filter's heading drift over the step's ``Δt``: ``heading_drift_deg_per_min``
  × Δt, correlated over a minute and so spread over its ``60 s / Δt`` steps
  (``σ_ψ = rate · Δt · √max(1, 60 s / Δt)``), as the attitude factor spreads the tilt's
  drift.  Without it, 100 steps of 0.017° claimed the pirate ring mission's heading to
  0.18° after 86 s, where the simulated AHRS had drifted up to 0.94°.

Each keyframe also gets the IMU's gravity direction in the base frame as an
attitude factor, whose σ is spread over the keyframes within
``estimator.attitude_correlation_m`` of travel (the attitude error is correlated
there, so those keyframes must not average it down as independent).
"""

from __future__ import annotations

import gtsam
import numpy as np
from numpy.typing import NDArray

from pipeslam.config import EstimatorConfig
from pipeslam.factors.imu import make_attitude_factor, make_gyro_factor
from pipeslam.factors.keys import C, X
from pipeslam.factors.wheel_calibration import (
    make_calibrated_encoder_factor,
    make_calibration_prior,
)

__all__ = ["add_first_keyframe", "add_wheel_inertial", "attitude_factor", "first_pose_prior", "heading_drift_sigma"]


def first_pose_prior(est: EstimatorConfig, T_pred: NDArray[np.float64], distance_m: float) -> gtsam.PriorFactorPose3:
    """Prior on X(0) at the dead reckoning's pose; the map frame is fixed at the first encoder sample.

    Tangent order ``[rx, ry, rz, tx, ty, tz]`` (base frame): roll and pitch
    σ the IMU's attitude, yaw ``first_pose_sigma_yaw_deg``, position the
    encoder's error over the ``distance_m`` already travelled (scale and
    random part) plus its floor.
    """
    sig_tilt = np.radians(est.attitude_sigma_deg)
    sig_t = est.encoder_sigma_floor_m + (est.encoder_scale_sigma_rel + est.encoder_sigma_rel) * abs(distance_m)
    sigmas = np.array([sig_tilt, sig_tilt, np.radians(est.first_pose_sigma_yaw_deg), sig_t, sig_t, sig_t])
    return gtsam.PriorFactorPose3(X(0), gtsam.Pose3(T_pred), gtsam.noiseModel.Diagonal.Sigmas(sigmas))


def add_first_keyframe(
    factors: gtsam.NonlinearFactorGraph, values: gtsam.Values, est: EstimatorConfig,
    T_pred: NDArray[np.float64], distance_m: float,
) -> None:
    """X(0)'s prior and the wheel calibration ``C(0)``: its prior and its start at [1, 0, 0]."""
    factors.add(first_pose_prior(est, T_pred, distance_m))
    factors.add(
        make_calibration_prior(
            C(0), est.encoder_scale_sigma_rel, np.radians(est.encoder_direction_sigma_deg)
        )
    )
    values.insert(C(0), np.array([1.0, 0.0, 0.0]))


def _keyframes_per_minute(interval_s: float) -> float:
    """``max(1, 60 s / Δt)``: how many keyframes share an orientation filter's drift over a minute.

    Each of them carries the shared error with its variance multiplied by
    this count, so together they count it once instead of averaging it down.
    """
    return max(1.0, 60.0 / max(interval_s, 1e-3))


def heading_drift_sigma(est: EstimatorConfig, interval_s: float) -> float:
    """σ (rad) of the orientation filter's heading drift over one step of ``interval_s``.

    ``rate · Δt · √max(1, 60 s / Δt)``: the drift over a minute is shared by
    that minute's steps (:func:`_keyframes_per_minute`, the attitude factor's
    model for the tilt).
    """
    dt = max(interval_s, 1e-3)
    rate_rad_s = np.radians(est.heading_drift_deg_per_min) / 60.0
    return float(rate_rad_s * dt * np.sqrt(_keyframes_per_minute(dt)))


def add_wheel_inertial(
    factors: gtsam.NonlinearFactorGraph, est: EstimatorConfig, k: int, T_prev_est: NDArray[np.float64],
    T_rel: NDArray[np.float64], step_m: float, interval_s: float,
) -> tuple[NDArray[np.float64], float]:
    """Encoder and gyro factors on X(k-1), X(k) over a step of ``step_m`` taking ``interval_s``.

    ``T_prev_est`` is X(k-1)'s current estimate ``T_map_base``. Returns X(k)'s
    dead-reckoned start ``T_prev_est · T_rel`` and the encoder's σ along the travel.
    """
    sig_along = est.encoder_sigma_rel * step_m + est.encoder_sigma_floor_m
    sig_lat = est.nonholonomic_sigma_rel * step_m + est.encoder_sigma_floor_m
    sig_rot = est.gyro_sigma_rad_per_m * step_m + est.gyro_sigma_floor_rad
    T_init = T_prev_est @ T_rel
    factors.add(
        make_calibrated_encoder_factor(
            X(k - 1), X(k), C(0), T_rel[:3, 3], [sig_along, sig_lat, sig_lat], kernel=est.encoder_kernel
        )
    )
    pair = gtsam.Values()
    pair.insert(X(k - 1), gtsam.Pose3(T_prev_est))
    pair.insert(X(k), gtsam.Pose3(T_init))
    up_base = T_init[:3, :3].T @ np.array([0.0, 0.0, 1.0])  # the map's z is the dead reckoning's vertical
    factors.add(
        make_gyro_factor(
            X(k - 1), X(k), T_rel[:3, :3], sig_rot, pair,
            heading_sigma_rad=heading_drift_sigma(est, interval_s), up_base=up_base,
        )
    )
    return T_init, sig_along


def attitude_factor(
    est: EstimatorConfig, k: int, up_base: NDArray[np.float64], step_m: float, elapsed_s: float, interval_s: float
) -> gtsam.NonlinearFactor:
    """The IMU's up direction in the base frame as an attitude factor on X(k).

    Two errors, each correlated, so that neither is averaged down as if the
    keyframes measured it independently:

    * ``attitude_sigma`` over ``attitude_correlation_m`` of travel, spread over
      the ``n = attitude_correlation_m / step`` keyframes in it (σ·√n);
    * the orientation filter's drift, ``attitude_drift_deg_per_min`` × the
      minutes ``elapsed_s`` since the first keyframe, correlated over a
      minute: spread over the ``60 s / interval_s`` keyframes of one.

    ``σ² = σ_att² max(1, n) + (drift · elapsed)² max(1, 60 / interval_s)``; where
    the accelerometer's gravity factors (:mod:`pipeslam.factors.accel`) are in
    the graph they take over the tilt as the drift term grows.
    """
    n_correlated = est.attitude_correlation_m / max(step_m, 0.1 * est.keyframe_distance_m)
    drift_rad = np.radians(est.attitude_drift_deg_per_min) * max(elapsed_s, 0.0) / 60.0
    variance = np.radians(est.attitude_sigma_deg) ** 2 * max(1.0, n_correlated) + drift_rad**2 * _keyframes_per_minute(
        interval_s
    )
    return make_attitude_factor(X(k), up_base, float(np.sqrt(variance)))
