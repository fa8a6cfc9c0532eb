"""The calibrated encoder factor: Jacobians, the plain factor at nominal calibration, recovering a crab."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest
from factor_checks import assert_jacobians_match, random_pose
from pipeslam.factors.encoder import make_encoder_factor
from pipeslam.factors.keys import C, X
from pipeslam.factors.wheel_calibration import (
    make_calibrated_encoder_factor,
    make_calibration_prior,
    travel_rotation,
)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_jacobians_match_central_differences(seed: int) -> None:
    rng = np.random.default_rng(seed)
    values = gtsam.Values()
    values.insert(X(0), random_pose(rng))
    values.insert(X(1), random_pose(rng))
    values.insert(C(0), np.array([1.0 + rng.normal(0, 0.05), rng.normal(0, 0.1), rng.normal(0, 0.1)]))
    factor = make_calibrated_encoder_factor(X(0), X(1), C(0), rng.normal(0, 0.1, 3), [0.01, 0.02, 0.03], kernel="none")
    assert_jacobians_match(factor, values)


def test_at_nominal_calibration_it_equals_the_plain_encoder_factor() -> None:
    rng = np.random.default_rng(4)
    values = gtsam.Values()
    values.insert(X(0), random_pose(rng))
    values.insert(X(1), random_pose(rng))
    values.insert(C(0), np.array([1.0, 0.0, 0.0]))
    m = np.array([0.05, 0.001, -0.002])
    calibrated = make_calibrated_encoder_factor(X(0), X(1), C(0), m, [0.01] * 3, kernel="none")
    plain = make_encoder_factor(X(0), X(1), 0.0, [0.01] * 3, t_meas=m, kernel="none")
    np.testing.assert_allclose(calibrated.unwhitenedError(values), plain.unwhitenedError(values), atol=1e-15)


def test_a_crabbing_robot_with_known_lateral_positions_recovers_its_travel_direction() -> None:
    """A base yawed 2° to its travel: the wall fixes y (1 mm), the encoder says (d, 0, 0)."""
    true_yaw, true_pitch, true_scale = np.radians(2.0), np.radians(-1.0), 1.0 / 1.01
    R_c = travel_rotation(true_yaw, true_pitch)
    n, step = 30, 0.05
    graph = gtsam.NonlinearFactorGraph()
    graph.add(gtsam.PriorFactorPose3(X(0), gtsam.Pose3(), gtsam.noiseModel.Isotropic.Sigma(6, 1e-6)))
    graph.add(make_calibration_prior(C(0), 0.02, np.radians(5.0)))
    values = gtsam.Values()
    values.insert(X(0), gtsam.Pose3())
    for k in range(1, n + 1):
        graph.add(make_calibrated_encoder_factor(X(k - 1), X(k), C(0), [step / true_scale, 0, 0], [1e-4] * 3, kernel="none"))
        graph.add(gtsam.BetweenFactorPose3(X(k - 1), X(k), gtsam.Pose3(), gtsam.noiseModel.Diagonal.Sigmas([1e-5] * 3 + [1e3] * 3)))
        p = k * step * (R_c @ [1.0, 0.0, 0.0])
        # the pipe wall: lateral and vertical position known to 1 mm, nothing along the axis
        graph.add(gtsam.PriorFactorPose3(X(k), gtsam.Pose3(gtsam.Rot3(), p), gtsam.noiseModel.Diagonal.Sigmas([1e3] * 3 + [1e3, 1e-3, 1e-3])))
        values.insert(X(k), gtsam.Pose3(gtsam.Rot3(), [k * step, 0.0, 0.0]))
    values.insert(C(0), np.array([1.0, 0.0, 0.0]))
    result = gtsam.LevenbergMarquardtOptimizer(graph, values).optimize()
    cov = gtsam.Marginals(graph, result).marginalCovariance(C(0))
    est = result.atVector(C(0))
    sig = np.sqrt(np.diag(cov))
    assert est[1] == pytest.approx(true_yaw, abs=3 * sig[1])
    assert est[2] == pytest.approx(true_pitch, abs=3 * sig[2])
    assert sig[1] < np.radians(0.1)  # 1 mm across 1.5 m of travel pins the direction
    assert est[0] == pytest.approx(1.0, abs=0.02 + 1e-9)  # the scale stays on its prior: nothing sees it
