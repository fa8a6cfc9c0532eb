"""IMU factors: attitude (gravity) and gyro rotation, both built-in."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest
from factor_checks import random_pose
from pipeslam.factors import (
    X,
    make_attitude_factor,
    make_gyro_factor,
    up_in_base_from_accel,
    up_in_base_from_orientation,
)

from pipeslam.errors import InputError
from pipeslam.geometry import matrix_from_rpy, quaternion_from_matrix


def _one(T: gtsam.Pose3) -> gtsam.Values:
    v = gtsam.Values()
    v.insert(X(0), T)
    return v


@pytest.mark.parametrize("tilt", [0.01, 0.05, 0.2])
def test_attitude_error_is_sine_of_tilt_and_ignores_yaw(tilt: float) -> None:
    f = make_attitude_factor(X(0), [0.0, 0.0, 1.0], 0.01)  # IMU says: base z is up
    for yaw in (0.0, 1.0, -2.5):
        T = gtsam.Pose3(gtsam.Rot3.Ypr(yaw, 0.0, tilt), np.zeros(3))  # rolled by `tilt`
        e = f.unwhitenedError(_one(T))
        assert e.shape == (2,)
        assert np.linalg.norm(e) == pytest.approx(np.sin(tilt), rel=1e-9)  # Unit3 tangent error
        up_true = T.rotation().unrotate(np.array([0.0, 0.0, 1.0]))
        g = make_attitude_factor(X(0), 3.0 * up_true, 0.01)  # any norm
        assert np.linalg.norm(g.unwhitenedError(_one(T))) < 1e-12


def test_up_direction_from_orientation_and_accelerometer() -> None:
    R_map_base = matrix_from_rpy([0.1, -0.2, 0.7])
    R_base_imu = matrix_from_rpy([np.pi, 0.0, np.pi / 2])  # IMU mounted upside down, turned
    R_world_imu = matrix_from_rpy([0.0, 0.0, 1.3]) @ R_map_base @ R_base_imu  # any world yaw
    expected = R_map_base.T @ np.array([0.0, 0.0, 1.0])
    got = up_in_base_from_orientation(quaternion_from_matrix(R_world_imu), R_base_imu)
    np.testing.assert_allclose(got, expected, atol=1e-12)
    accel = R_world_imu.T @ np.array([0.0, 0.0, 9.81])
    np.testing.assert_allclose(up_in_base_from_accel(accel, R_base_imu), expected, atol=1e-12)
    with pytest.raises(InputError, match="accel_imu must be a finite non-zero vector"):
        up_in_base_from_accel([0.0, 0.0, 0.0], R_base_imu)


def test_gyro_factor_rotation_rows_are_exact_whatever_the_translation() -> None:
    rng = np.random.default_rng(51)
    sig = np.array([0.01, 0.02, 0.03])
    for _ in range(5):
        T_i, T_j = random_pose(rng), random_pose(rng, trans=20.0)
        dR = random_pose(rng).rotation()
        v = gtsam.Values()
        v.insert(X(0), T_i)
        v.insert(X(1), T_j)
        expected = gtsam.Rot3.Logmap(dR.between(T_i.rotation().between(T_j.rotation()))) / sig
        for values in (None, v):  # translation not filled, then filled from the estimate
            f = make_gyro_factor(X(0), X(1), dR.matrix(), sig, values)
            e = f.whitenedError(v)
            np.testing.assert_allclose(e[:3], expected, atol=1e-9)
            assert np.all(np.abs(e[3:]) < 1e-4)
    with pytest.raises(InputError, match=r"gyro delta_R must be a 3x3 rotation"):
        make_gyro_factor(X(0), X(1), np.eye(2), 0.01)


def test_a_heading_drift_widens_the_gyro_factor_about_the_vertical_only() -> None:
    """Covariance ``diag(σ²) + σ_ψ² u uᵀ``, u the map's vertical in base j; a drift about it is cheap."""
    rng = np.random.default_rng(52)
    sig, sig_psi = np.array([1e-3, 1e-3, 1e-3]), 0.02
    T_i = random_pose(rng)
    R_j = gtsam.Rot3.Expmap(rng.normal(0.0, 0.3, 3))
    u = R_j.matrix().T @ np.array([0.0, 0.0, 1.0])
    f = make_gyro_factor(X(0), X(1), np.eye(3), sig, heading_sigma_rad=sig_psi, up_base=3.0 * u)
    cov = np.linalg.inv(f.noiseModel().information())[:3, :3]
    np.testing.assert_allclose(cov, np.diag(sig**2) + sig_psi**2 * np.outer(u, u), rtol=1e-9, atol=1e-15)
    # a 1° turn between the two samples about the map's vertical, then about a horizontal axis
    for axis, expected_sigma in (([0.0, 0.0, 1.0], np.hypot(sig[0], sig_psi)), ([1.0, 0.0, 0.0], sig[0])):
        R_map_j = gtsam.Rot3.Expmap(np.radians(1.0) * np.array(axis)).compose(T_i.rotation())
        values = gtsam.Values()
        values.insert(X(0), T_i)
        values.insert(X(1), gtsam.Pose3(R_map_j, T_i.translation()))
        g = make_gyro_factor(X(0), X(1), np.eye(3), sig, heading_sigma_rad=sig_psi,
                             up_base=R_map_j.matrix().T @ [0.0, 0.0, 1.0])
        assert np.linalg.norm(g.whitenedError(values)[:3]) == pytest.approx(np.radians(1.0) / expected_sigma, rel=1e-3)
    with pytest.raises(InputError, match=r"needs up_base"):
        make_gyro_factor(X(0), X(1), np.eye(3), sig, heading_sigma_rad=sig_psi)
