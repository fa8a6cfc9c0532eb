"""Axis-line factor: Jacobians against central differences, zero at the truth, the fit's geometry."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest
from factor_checks import assert_jacobians_match, random_pose
from pipeslam.factors.axis_line import make_axis_line_factor
from pipeslam.factors.keys import A, X

from pipeslam.errors import InputError


def _measured_line(T_map_base: gtsam.Pose3, T_map_axis: gtsam.Pose3, s: float):
    """The true axis in the base frame: direction, the point at axial s, a perpendicular basis."""
    T_base_axis = T_map_base.between(T_map_axis).matrix()
    d = T_base_axis[:3, 0]
    p = T_base_axis[:3, 3] + s * d
    return d, p, T_base_axis[:3, 1:3].T


@pytest.mark.parametrize("seed", range(5))
def test_jacobians_match_central_differences(seed: int) -> None:
    rng = np.random.default_rng(seed)
    values = gtsam.Values()
    values.insert(X(0), random_pose(rng))
    values.insert(A(0), random_pose(rng))
    # a measurement a little off the current estimate: non-zero error, non-trivial λ
    d, p, U = _measured_line(values.atPose3(X(0)), values.atPose3(A(0)).compose(random_pose(rng, 0.05, 0.02)), 0.7)
    factor = make_axis_line_factor(X(0), A(0), d, p, U, np.diag([1e-4, 1e-4, 1e-6, 1e-6]))
    assert_jacobians_match(factor, values, rtol=1e-5)


def test_zero_at_truth_blind_to_roll_and_axial_shift() -> None:
    rng = np.random.default_rng(7)
    T_x, T_a = random_pose(rng), random_pose(rng)
    d, p, U = _measured_line(T_x, T_a, 0.4)
    factor = make_axis_line_factor(X(0), A(0), -d, p, U, np.eye(4) * 1e-6)  # sign of d does not matter
    values = gtsam.Values()
    values.insert(X(0), T_x)
    # sliding and rolling the axis frame along/about its own axis leaves the line unchanged
    values.insert(A(0), T_a.compose(gtsam.Pose3(gtsam.Rot3.Rx(0.3), np.array([0.25, 0.0, 0.0]))))
    np.testing.assert_allclose(factor.unwhitenedError(values), 0.0, atol=1e-12)


def test_offset_error_is_the_distance_at_the_fit_point() -> None:
    T_x = gtsam.Pose3()
    T_a = gtsam.Pose3(gtsam.Rot3(), np.array([0.0, 0.002, -0.001]))  # axis along x, 2 mm left, 1 mm down
    U = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    factor = make_axis_line_factor(X(0), A(0), [1.0, 0.0, 0.0], [0.3, 0.0, 0.0], U, np.eye(4) * 1e-6)
    values = gtsam.Values()
    values.insert(X(0), T_x)
    values.insert(A(0), T_a)
    np.testing.assert_allclose(factor.unwhitenedError(values), [0.0, 0.0, 0.002, -0.001], atol=1e-12)


def test_rejects_a_basis_not_perpendicular() -> None:
    with pytest.raises(InputError, match="basis_base must be two orthonormal rows"):
        make_axis_line_factor(X(0), A(0), [1.0, 0, 0], [0, 0, 0], np.eye(3)[:2], np.eye(4))


def test_measurement_from_a_fit_carries_its_covariance_and_the_jitter_term() -> None:
    from pipeslam.factors.axis_line import axis_line_measurement

    from pipeslam.cylinder import fit_cylinder

    rng = np.random.default_rng(11)
    n = 2000
    x = rng.uniform(0.0, 0.05, n)
    theta = rng.uniform(-np.pi, np.pi, n)
    rho = 0.06 + rng.normal(0.0, 5e-5, n)
    points = np.column_stack([x, rho * np.cos(theta), rho * np.sin(theta)])
    fit = fit_cylinder(points, sigmas=np.full(n, 5e-5))
    basis, cov = axis_line_measurement(fit, points, 1)
    np.testing.assert_allclose(basis @ basis.T, np.eye(2), atol=1e-12)
    np.testing.assert_allclose(basis @ fit.direction, 0.0, atol=1e-12)
    np.testing.assert_allclose(np.diag(cov)[[2, 3]], np.diag(fit.covariance)[[0, 1]], rtol=1e-9)
    _, cov_j = axis_line_measurement(fit, points, 9, jitter_m=3e-4)
    span = np.ptp(points @ fit.direction)
    np.testing.assert_allclose(np.diag(cov_j - cov), [12 * 9e-8 / (9 * span**2)] * 2 + [9e-8 / 9] * 2, rtol=1e-9)
