"""Every factor's whitened Jacobians match central differences on the manifold."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest
from factor_checks import assert_jacobians_match, random_pose, wall_points_base
from pipeslam.factors import (
    A,
    AxisFit,
    R,
    X,
    make_attitude_factor,
    make_axis_fit_factors,
    make_axis_gauge_factor,
    make_axis_pose_gauge_factor,
    make_bend_factor,
    make_cylinder_factor,
    make_encoder_between_factor,
    make_encoder_factor,
    make_gyro_factor,
    make_icp_factor,
    make_joint_between_factor,
    make_joint_factor,
    make_ring_factor,
)


def _values(seed: int) -> gtsam.Values:
    rng = np.random.default_rng(seed)
    v = gtsam.Values()
    for k in range(2):
        v.insert(X(k), random_pose(rng))
        v.insert(A(k), random_pose(rng))
        v.insert(R(k), np.array([0.3 + rng.uniform(0, 0.2)]))
    return v


def _wall(seed: int, v: gtsam.Values, n: int = 40, outliers: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    pts = wall_points_base(rng, v.atPose3(A(0)), 0.4, v.atPose3(X(0)), n, sigma=0.01)
    pts[:outliers] *= 0.7  # points well inside the wall exercise the kernels' outer branch
    return pts


def _rotation(seed: int) -> np.ndarray:
    return random_pose(np.random.default_rng(seed)).rotation().matrix()


BUILDERS = {
    "encoder": lambda v: make_encoder_factor(X(0), X(1), 0.4, [0.01, 0.02, 0.03], kernel="none"),
    "encoder_t_meas": lambda v: make_encoder_factor(
        X(0), X(1), 0.0, [0.01, 0.02, 0.03], t_meas=[0.3, 0.1, -0.05], kernel="none"
    ),
    "encoder_between": lambda v: make_encoder_between_factor(
        X(0), X(1), 0.4, [0.01, 0.02, 0.03], _rotation(7), 0.01, kernel="none"
    ),
    "attitude": lambda v: make_attitude_factor(X(0), [0.1, -0.2, 1.0], 0.01),
    "gyro": lambda v: make_gyro_factor(X(0), X(1), _rotation(8), [0.01, 0.02, 0.03], v),
    "icp": lambda v: make_icp_factor(
        X(0), X(1), random_pose(np.random.default_rng(9)), np.diag([1e4, 1e4, 1e4, 1e2, 1e4, 1e4])
    ),
    "cylinder": lambda v: make_cylinder_factor(X(0), A(0), R(0), _wall(1, v), 0.01),
    "cylinder_huber": lambda v: make_cylinder_factor(
        X(0), A(0), R(0), _wall(1, v, outliers=8), np.linspace(0.005, 0.02, 40), kernel="huber"
    ),
    "cylinder_cauchy": lambda v: make_cylinder_factor(
        X(0), A(0), R(0), _wall(1, v, outliers=8), 0.01, kernel="cauchy", kernel_width=2.0
    ),
    "ring": lambda v: make_ring_factor(
        X(0), A(0), R(0), _wall(2, v), np.tile(np.diag([4e-4, 1e-4, 2e-4]), (40, 1, 1))
    ),
    "joint": lambda v: make_joint_factor(A(0), A(1), 0.05, 0.01),
    "joint_between": lambda v: make_joint_between_factor(A(0), A(1), 0.05, 0.01, v),
    "bend": lambda v: make_bend_factor(A(0), A(1), 0.01),
    "axis_fit": lambda v: make_axis_fit_factors(
        X(0),
        A(0),
        R(0),
        AxisFit(np.array([1.0, 0.1, 0.0]), np.array([0, 0.05, 0]), 0.4, 0.01, 0.005, 0.002),
        v,
    )[0],
    "radius_prior": lambda v: make_axis_fit_factors(
        X(0),
        A(0),
        R(0),
        AxisFit(np.array([1.0, 0.1, 0.0]), np.array([0, 0.05, 0]), 0.4, 0.01, 0.005, 0.002),
        v,
    )[1],
    "axis_gauge": lambda v: make_axis_gauge_factor(A(0), random_pose(np.random.default_rng(3))),
    "axis_pose_gauge": lambda v: make_axis_pose_gauge_factor(X(0), A(0), random_pose(np.random.default_rng(4))),
}


@pytest.mark.parametrize("name", sorted(BUILDERS))
@pytest.mark.parametrize("seed", [11, 12, 13])
def test_jacobians_match_central_differences(name: str, seed: int) -> None:
    values = _values(seed)
    factor = BUILDERS[name](values)
    assert factor.whitenedError(values).size > 0
    assert_jacobians_match(factor, values)


def test_bend_jacobian_near_parallel_axes() -> None:
    """The regularised coplanarity error stays differentiable as the bend angle → 0."""
    values = _values(5)
    T = values.atPose3(A(0))
    values.update(A(1), T.compose(gtsam.Pose3.Expmap(np.array([1e-5, 2e-5, -1e-5, 1.0, 0.2, 0.1]))))
    assert_jacobians_match(make_bend_factor(A(0), A(1), 0.01), values)
