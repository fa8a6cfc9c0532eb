"""The accelerometer gravity factor: error, its bias, Jacobians, and the built-in attitude factor it agrees with."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest
from factor_checks import assert_jacobians_match, random_pose
from pipeslam.factors.accel import make_accel_bias_prior, make_accel_gravity_factor
from pipeslam.factors.imu import make_attitude_factor
from pipeslam.factors.keys import G, X

from pipeslam.errors import InputError


def _values(T: gtsam.Pose3, bias: np.ndarray) -> gtsam.Values:
    values = gtsam.Values()
    values.insert(X(2), T)
    values.insert(G(0), bias)
    return values


def test_zero_where_the_specific_force_is_up_plus_the_bias() -> None:
    rng = np.random.default_rng(3)
    T = random_pose(rng)
    bias = np.array([0.004, -0.002, 0.001])
    m = T.rotation().matrix().T @ np.array([0.0, 0.0, 1.0]) + bias
    f = make_accel_gravity_factor(X(2), G(0), m, 0.002)
    np.testing.assert_allclose(f.unwhitenedError(_values(T, bias)), 0.0, atol=1e-15)
    # without the bias in the graph's value, the error is the bias, whitened by σ
    assert 2.0 * f.error(_values(T, np.zeros(3))) == pytest.approx(float(bias @ bias) / 0.002**2, rel=1e-9)


def test_a_tilt_shows_as_its_angle() -> None:
    """Pitching the pose by a small θ moves Rᵀẑ by θ across: error ≈ θ/σ whitened."""
    m = np.array([0.0, 0.0, 1.0])
    f = make_accel_gravity_factor(X(2), G(0), m, 1e-3)
    theta = 2e-3
    pitched = gtsam.Pose3(gtsam.Rot3.Ry(theta), np.zeros(3))
    assert np.sqrt(2.0 * f.error(_values(pitched, np.zeros(3)))) == pytest.approx(2.0, rel=1e-3)


def test_jacobians_match_numerical_derivatives() -> None:
    rng = np.random.default_rng(11)
    for _ in range(5):
        T = random_pose(rng)
        m = rng.normal(0, 0.05, 3) + np.array([0.0, 0.0, 1.0])
        f = make_accel_gravity_factor(X(2), G(0), m, 0.003)
        assert_jacobians_match(f, _values(T, rng.normal(0, 0.01, 3)))


def test_agrees_with_the_built_in_attitude_factor_without_bias() -> None:
    """With b = 0 and |m| = 1 both factors see the same tilt: equal costs to first order."""
    rng = np.random.default_rng(5)
    for _ in range(5):
        T_true = random_pose(rng, rot=0.3)
        up = T_true.rotation().matrix().T @ np.array([0.0, 0.0, 1.0])
        tilted = T_true.compose(gtsam.Pose3(gtsam.Rot3.Expmap(rng.normal(0, 1e-3, 3)), np.zeros(3)))
        ours = make_accel_gravity_factor(X(2), G(0), up, 1e-3).error(_values(tilted, np.zeros(3)))
        values = gtsam.Values()
        values.insert(X(2), tilted)
        builtin = make_attitude_factor(X(2), up, 1e-3).error(values)
        assert ours == pytest.approx(builtin, rel=1e-3)


def test_bias_prior_and_bad_measurements() -> None:
    prior = make_accel_bias_prior(G(0), 0.005)
    values = gtsam.Values()
    values.insert(G(0), np.array([0.005, 0.0, 0.0]))
    assert 2.0 * prior.error(values) == pytest.approx(1.0, rel=1e-9)
    with pytest.raises(InputError, match="near unit length"):
        make_accel_gravity_factor(X(0), G(0), [0.0, 0.0, 9.81], 0.01)  # m/s², not g
    with pytest.raises(InputError, match="near unit length"):
        make_accel_gravity_factor(X(0), G(0), [np.nan, 0.0, 1.0], 0.01)
