"""The scaled encoder factor: Jacobians, agreement with the plain encoder factor, scale recovery."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest
from factor_checks import assert_jacobians_match, random_pose
from pipeslam.factors.encoder import make_encoder_factor
from pipeslam.factors.keys import S, X
from pipeslam.factors.wheel_scale import make_scale_prior, make_scaled_encoder_factor


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_jacobians_match_central_differences(seed: int) -> None:
    rng = np.random.default_rng(seed)
    values = gtsam.Values()
    values.insert(X(0), random_pose(rng))
    values.insert(X(1), random_pose(rng))
    values.insert(S(0), np.array([1.0 + rng.normal(0, 0.05)]))
    factor = make_scaled_encoder_factor(X(0), X(1), S(0), rng.normal(0, 0.1, 3), [0.01, 0.02, 0.03], kernel="none")
    assert_jacobians_match(factor, values)


def test_at_unit_scale_it_equals_the_plain_encoder_factor() -> None:
    rng = np.random.default_rng(4)
    values = gtsam.Values()
    values.insert(X(0), random_pose(rng))
    values.insert(X(1), random_pose(rng))
    values.insert(S(0), np.array([1.0]))
    m = np.array([0.05, 0.001, -0.002])
    scaled = make_scaled_encoder_factor(X(0), X(1), S(0), m, [0.01, 0.01, 0.01], kernel="none")
    plain = make_encoder_factor(X(0), X(1), 0.0, [0.01, 0.01, 0.01], t_meas=m, kernel="none")
    np.testing.assert_allclose(scaled.unwhitenedError(values), plain.unwhitenedError(values), atol=1e-15)


def test_a_chain_with_one_known_length_recovers_the_scale() -> None:
    """Straight steps of 0.05 m read by an encoder 2 % long; the end position is known to 1 mm."""
    graph = gtsam.NonlinearFactorGraph()
    values = gtsam.Values()
    n, step, true_scale = 40, 0.05, 1.0 / 1.02
    tight = gtsam.noiseModel.Isotropic.Sigma(6, 1e-6)
    graph.add(gtsam.PriorFactorPose3(X(0), gtsam.Pose3(), tight))
    graph.add(make_scale_prior(S(0), 0.05))
    for k in range(1, n + 1):
        graph.add(make_scaled_encoder_factor(X(k - 1), X(k), S(0), [step / true_scale, 0, 0], [1e-4] * 3, kernel="none"))
        graph.add(gtsam.BetweenFactorPose3(X(k - 1), X(k), gtsam.Pose3(), gtsam.noiseModel.Diagonal.Sigmas([1e-4] * 3 + [1e3] * 3)))
    end = gtsam.noiseModel.Diagonal.Sigmas([1e3] * 3 + [1e-3] * 3)
    graph.add(gtsam.PriorFactorPose3(X(n), gtsam.Pose3(gtsam.Rot3(), [n * step, 0, 0]), end))
    for k in range(n + 1):
        values.insert(X(k), gtsam.Pose3(gtsam.Rot3(), [k * step / true_scale, 0, 0]))
    values.insert(S(0), np.array([1.0]))
    result = gtsam.LevenbergMarquardtOptimizer(graph, values).optimize()
    sigma = np.sqrt(gtsam.Marginals(graph, result).marginalCovariance(S(0))[0, 0])
    assert result.atVector(S(0))[0] == pytest.approx(true_scale, abs=3 * sigma)
    assert sigma < 0.001  # 1 mm over 2 m pins the scale to 0.05 %
