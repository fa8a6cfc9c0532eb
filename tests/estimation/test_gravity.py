"""The accelerometer's gravity measurement per keyframe: the base's own acceleration removed, an honest σ."""

from __future__ import annotations

import numpy as np
import pytest

from pipeslam.estimation.gravity import STANDARD_GRAVITY_M_S2, AccelGravity
from pipeslam.geometry import matrix_from_rpy
from pipeslam.types import ImuSample

G = STANDARD_GRAVITY_M_S2
RATE_HZ = 200.0


def _ramp_trajectory(pitch_rad: float, accel_m_s2: float, v0: float = 0.1):
    """Straight travel along a base pitched by ``pitch_rad``, speeding up at ``accel_m_s2``."""
    R = matrix_from_rpy(np.array([0.0, pitch_rad, 0.0]))

    def poses_at(t_ns):
        t = np.asarray(t_ns, dtype=float) * 1e-9
        s = v0 * t + 0.5 * accel_m_s2 * t**2
        T = np.tile(np.eye(4), (len(t), 1, 1))
        T[:, :3, :3] = R
        T[:, :3, 3] = s[:, None] * R[:, 0]
        return T

    accel_map = accel_m_s2 * R[:, 0]
    return poses_at, R, accel_map


def _turn_trajectory(speed: float, radius: float):
    """A level circle at constant speed: centripetal acceleration v²/r towards the centre."""
    omega = speed / radius

    def poses_at(t_ns):
        t = np.asarray(t_ns, dtype=float) * 1e-9
        yaw = omega * t
        c, s = np.cos(yaw), np.sin(yaw)
        T = np.tile(np.eye(4), (len(t), 1, 1))
        T[:, 0, 0], T[:, 0, 1], T[:, 1, 0], T[:, 1, 1] = c, -s, s, c
        T[:, :3, 3] = np.column_stack([radius * s, radius * (1 - c), np.zeros_like(t)])
        return T

    def accel_map(t):
        yaw = omega * t
        return speed**2 / radius * np.column_stack([-np.sin(yaw), np.cos(yaw), np.zeros_like(t)])

    return poses_at, accel_map


def _feed(gravity, t_s, f_imu):
    for t, f in zip(t_s, f_imu, strict=True):
        gravity.add(ImuSample(round(t * 1e9), None, np.zeros(3), f))


def test_a_speeding_up_pitched_robot_reads_its_tilt_and_bias() -> None:
    T_base_imu = np.eye(4)
    T_base_imu[:3, :3] = matrix_from_rpy(np.radians([0.0, 0.0, 90.0]))  # mounted turned, as on sewer
    R_base_imu = T_base_imu[:3, :3]
    poses_at, R, accel_map = _ramp_trajectory(np.radians(2.0), 0.3)
    bias_imu = np.array([0.03, -0.02, 0.01])
    t = np.arange(1.0, 3.0, 1.0 / RATE_HZ)
    f_base = (R.T @ (accel_map + np.array([0.0, 0.0, G])))[None, :].repeat(len(t), 0)
    _feed(gravity := AccelGravity(T_base_imu), t, f_base @ R_base_imu + bias_imu)  # rows R_imu_base f
    gravity.measure(int(2.0e9), poses_at)
    m = gravity.measure(int(2.5e9), poses_at)
    expected = R.T @ np.array([0.0, 0.0, 1.0]) + R_base_imu @ bias_imu / G
    np.testing.assert_allclose(m.specific_force_over_g, expected, atol=1e-9)
    assert m.n_samples == 100
    # the 0.3 m/s² it took out counts in its σ: a wrong speed would leave up to that much
    assert m.sigma == pytest.approx(0.3 / G, rel=0.05)


def test_a_turn_has_its_centripetal_acceleration_taken_out() -> None:
    poses_at, accel_map = _turn_trajectory(speed=0.3, radius=0.5)  # 0.18 m/s², 1.05° of tilt if left in
    t = np.arange(0.0, 1.6, 1.0 / RATE_HZ)
    R = poses_at((t * 1e9).astype(np.int64))[:, :3, :3]
    f_base = np.einsum("nji,nj->ni", R, accel_map(t) + np.array([0.0, 0.0, G]))
    _feed(gravity := AccelGravity(np.eye(4)), t, f_base)
    gravity.measure(int(1.0e9), poses_at)
    m = gravity.measure(int(1.5e9), poses_at)
    tilt_error = np.linalg.norm(m.specific_force_over_g - [0.0, 0.0, 1.0])
    assert tilt_error < 0.1 * 0.18 / G  # a tenth of what was removed
    assert tilt_error < m.sigma


def test_sigma_matches_the_spread_over_noise_draws() -> None:
    poses_at, _, _ = _ramp_trajectory(0.0, 0.0)
    t = np.arange(0.0, 1.0, 1.0 / RATE_HZ)
    means, sigmas = [], []
    for seed in range(200):
        rng = np.random.default_rng(seed)
        gravity = AccelGravity(np.eye(4))
        _feed(gravity, t, np.array([0.0, 0.0, G]) + rng.normal(0.0, 0.3, (len(t), 3)))
        gravity.measure(int(0.5e9), poses_at)
        m = gravity.measure(int(0.995e9), poses_at)
        means.append(m.specific_force_over_g)
        sigmas.append(m.sigma)
    spread = np.std(np.asarray(means)[:, :2], axis=0).mean()
    assert spread == pytest.approx(np.mean(sigmas), rel=0.15)


def test_no_measurement_without_accelerometer_or_from_samples_not_in_m_s2() -> None:
    poses_at, _, _ = _ramp_trajectory(0.0, 0.0)
    gravity = AccelGravity(np.eye(4))
    for k in range(100):
        gravity.add(ImuSample(k * 5_000_000, np.array([0.0, 0.0, 0.0, 1.0]), None, None))
    assert gravity.measure(int(0.4e9), poses_at) is None
    t = np.arange(0.4, 1.0, 1.0 / RATE_HZ)
    _feed(gravity, t, np.tile([0.0, 0.0, 1.0], (len(t), 1)))  # in g, not m/s²
    assert gravity.measure(int(0.9e9), poses_at) is None
    assert gravity.rejected == 1
