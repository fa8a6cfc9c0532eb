"""Seeded Monte-Carlo check that the registration information is honest (NEES against truth)."""

from __future__ import annotations

import numpy as np
import pytest
from test_lidar_frontend import _config
from test_lidar_synth import pose_fn, simulate_scans, straight_pipe

from pipeslam.frontend.lidar import LidarFrontend
from pipeslam.sim.replay import registration_errors

RADIUS = 0.3
SPEED = 0.1  # m/s: 1 cm per 10 Hz frame
# the prediction below is the true motion with a travel miscount of up to ±3 % (σ 1.7 %):
# the front end's model of the prediction's error (reference_covariance) is told so
PREDICTION_MODEL = [
    "estimator.gyro_sigma_rad_per_m=1e-9",
    "estimator.gyro_sigma_floor_rad=1e-9",
    "estimator.nonholonomic_sigma_rel=1e-9",
    "estimator.encoder_sigma_floor_m=1e-9",
    "estimator.encoder_sigma_rel=0.017",
]


def _nees(world, seeds, range_sigma):
    """NEES of every keyframe-to-keyframe registration of drives through ``world``, one per seed.

    Each drive starts elsewhere (``x0``), with its own scan pattern phase, noise
    and a dead reckoning that miscounts travel by up to ±3 %.
    """
    nees = []
    for seed in seeds:
        t0_ns = seed * 10**9
        truth = pose_fn(speed=SPEED, yaw_rate=0.05, lateral_amp=0.01, lateral_hz=0.3, x0=0.1 * seed)
        scans = simulate_scans(
            world, truth, 26, points_per_frame=2500, range_sigma=range_sigma, seed=seed, t0_ns=t0_ns
        )
        scale = 1.0 + np.random.default_rng(seed).uniform(-0.03, 0.03)
        x_start = truth(np.array([t0_ns]))[0, 0, 3]

        def predicted(t_ns, truth=truth, scale=scale, x_start=x_start):
            T = truth(t_ns).copy()
            T[:, 0, 3] = x_start + scale * (T[:, 0, 3] - x_start)
            return T

        frontend = LidarFrontend(_config(["frontend.lidar.keyframe_distance_m=0.05", *PREDICTION_MODEL]))
        keyframes = [kf for s in scans if (kf := frontend.add_scan(s, predicted)) is not None]
        assert all(kf.registration is not None for kf in keyframes[1:])
        errors, informations, _ = registration_errors(keyframes, truth)
        nees.extend(np.einsum("ki,kij,kj->k", errors, informations, errors).tolist())
    return np.array(nees)


def test_registration_nees_is_consistent_in_a_straight_pipe():
    nees = _nees(straight_pipe(radius=RADIUS), seeds=(1, 2, 3), range_sigma=0.005)
    assert len(nees) >= 9
    assert 3.0 <= nees.mean() <= 12.0, nees.round(1)


@pytest.mark.xfail(
    strict=True,
    reason="at joints (5 mm noise) NEES mean 13.2 / 17.1 / 6.2 over seeds 1-3 / 4-6 / 7-9, "
    "median 8.1 / 3.7 / 4.1, with the prediction's error model: one or two pairs per three "
    "drives reach 25-131 (overconfident about the axial slide: which noisy joint-face points are "
    "labelled off the wall depends on the viewpoint), the rest lie at 1-10",
)
def test_registration_nees_is_consistent_at_joints():
    world = straight_pipe(radius=RADIUS, joints=(1.0, 1.5, 2.0), gap_depth=0.03, gap_width=0.05)
    nees = _nees(world, seeds=(1, 2, 3, 4, 5, 6), range_sigma=0.005)
    assert len(nees) >= 18
    assert 3.0 <= nees.mean() <= 12.0, nees.round(1)
