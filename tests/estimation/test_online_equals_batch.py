"""Online (fixed-lag) and batch end in the same place when an early registration is a screw.

The sewer mission (seed 32) showed it: the first moving keyframe's registration
knew its slide along the pipe only together with its roll (a screw), 1.9 mm
marginally but 0.09 mm given the roll, which the graph has from the IMU.  Kept
as a joint (roll, slide) information it set the encoder scale ``C(0)`` 1.6 % off
for 9 m; the encoder factors' Cauchy weights were then frozen at that scale as
they left the online window, while batch re-weighted them at the final
solution, and the two modes ended 403 mm apart.  Here the same story in 4 m of
straight pipe: a screw registration 3 mm long at the first step, honest 1 mm
registrations 2-3 m later, the true encoder scale 0.98, a 1 m window.
"""

from __future__ import annotations

import gtsam
import numpy as np
from pipeslam.factors.imu import make_attitude_factor, make_gyro_factor
from pipeslam.factors.keys import C, X
from pipeslam.factors.wheel_calibration import (
    make_calibrated_encoder_factor,
    make_calibration_prior,
)

from pipeslam.estimation.lidar_icp import IcpCheck
from pipeslam.estimation.smoother import BatchSmoother, OnlineSmoother
from pipeslam.frontend.icp_information import Registration

_STEP_M = 0.1
_SCALE = 0.98  # true travel per encoder metre
_AXIS = (np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 0.1]))  # axis 10 cm above the base


def _covariance(sigma_roll: float, sigma_slide: float, rho: float) -> np.ndarray:
    """Registration covariance [rx ry rz tx ty tz]: roll and slide as given (correlation rho), rest tight."""
    cov = np.diag([sigma_roll**2, 1e-8, 1e-8, sigma_slide**2, 1e-8, 1e-8])
    cov[0, 3] = cov[3, 0] = rho * sigma_roll * sigma_slide
    return cov


def _registration(slide_m: float, cov: np.ndarray) -> Registration:
    T = np.eye(4)
    T[0, 3] = slide_m
    info = np.linalg.inv(cov)
    lam, vec = np.linalg.eigh(info)
    return Registration(T, info, lam, vec, 1e-3, 1000, 1.0, True, 1e-3)


def _final_position(smoother: OnlineSmoother | BatchSmoother, n: int) -> np.ndarray:
    check = IcpCheck(0.5, 15, blind_only=True)
    m = np.array([_STEP_M / _SCALE, 0.0, 0.0])
    sig_along = 0.003 * _STEP_M + 3e-4
    sig_lat = 0.02 * _STEP_M + 3e-4
    screw = _covariance(0.02, 0.002, 0.999)
    honest = _covariance(0.1, 0.001, 0.0)
    blind = _covariance(0.1, 1.0, 0.0)
    for k in range(n):
        factors, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
        current = smoother.current()
        if k == 0:
            sigmas = np.r_[np.full(3, 1e-3), np.full(3, 3e-4)]
            factors.add(gtsam.PriorFactorPose3(X(0), gtsam.Pose3(), gtsam.noiseModel.Diagonal.Sigmas(sigmas)))
            factors.add(make_calibration_prior(C(0), 0.02, np.radians(3.0)))
            values.insert(C(0), np.array([1.0, 0.0, 0.0]))
            start = gtsam.Pose3()
        else:
            factors.add(make_calibrated_encoder_factor(X(k - 1), X(k), C(0), m, [sig_along, sig_lat, sig_lat]))
            factors.add(make_gyro_factor(X(k - 1), X(k), np.eye(3), 0.003 * _STEP_M + 2e-4))
            cov = screw if k == 1 else honest if 20 <= k < 30 else blind
            slide = _STEP_M + (0.003 if k == 1 else 0.0)  # the screw is 3 mm long, its roll right
            scale = float(current.atVector(C(0))[0])
            factors.add(check.factor(X(k - 1), X(k), _registration(slide, cov), m, sig_along, scale, _AXIS).factor)
            start = current.atPose3(X(k - 1)).compose(gtsam.Pose3(gtsam.Rot3(), m))
        factors.add(make_attitude_factor(X(k), np.array([0.0, 0.0, 1.0]), np.radians(0.15)))
        values.insert(X(k), start)
        smoother.add(factors, values, {X(k): k * _STEP_M, C(0): k * _STEP_M})
    result = smoother.finish([X(k) for k in range(n)])
    return result.poses[X(n - 1)][:3, 3]


def test_online_ends_within_5_mm_of_batch_after_an_early_screw_registration() -> None:
    n = 40
    online = _final_position(OnlineSmoother(1.0), n)
    batch = _final_position(BatchSmoother(1.0), n)
    # with the roll and slide kept jointly the two ended 26 mm apart
    assert float(np.linalg.norm(online - batch)) < 5e-3
    # and both near the truth: the honest registrations fix the scale to ~0.1 %
    true_end = (n - 1) * _STEP_M
    for end in (online, batch):
        assert abs(end[0] - true_end) < 0.015
