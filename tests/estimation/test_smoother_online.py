"""The fixed-lag smoother against the batch one on small synthetic graphs with closed-form answers."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest
from pipeslam.factors.keys import R, X

from pipeslam.errors import EstimationError
from pipeslam.estimation.smoother import BatchSmoother, OnlineSmoother


def _chain(smoother: OnlineSmoother | BatchSmoother, n: int, step_m: float, sigma_step: float) -> None:
    """Poses along x one ``step_m`` apart (between factors of σ ``sigma_step``); a radius seen by the first 3.

    ``R(0)`` gets one measurement of 0.15 m (σ 1 mm) from each of the first three poses and is
    stamped with their travelled distance, so it leaves a 1 m window long before the end.
    """
    pose_noise = gtsam.noiseModel.Diagonal.Sigmas(np.r_[np.full(3, 1e-3), np.full(3, sigma_step)])
    for k in range(n):
        factors, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
        stamps = {X(k): k * step_m}
        values.insert(X(k), gtsam.Pose3(gtsam.Rot3(), np.array([k * step_m, 0.0, 0.0])))
        if k == 0:
            factors.add(gtsam.PriorFactorPose3(X(0), gtsam.Pose3(), pose_noise))
            values.insert(R(0), np.array([0.15]))
        else:
            step = gtsam.Pose3(gtsam.Rot3(), np.array([step_m, 0.0, 0.0]))
            factors.add(gtsam.BetweenFactorPose3(X(k - 1), X(k), step, pose_noise))
        if k < 3:
            factors.add(gtsam.PriorFactorVector(R(0), np.array([0.15]), gtsam.noiseModel.Isotropic.Sigma(1, 1e-3)))
            stamps[R(0)] = k * step_m
        smoother.add(factors, values, stamps)


def test_a_radius_that_left_the_window_keeps_its_marginal() -> None:
    """Three independent 1 mm measurements: σ = 1 mm / √3, online as in batch, after the piece has left."""
    n = 40
    online, batch = OnlineSmoother(1.0), BatchSmoother(1.0)
    for smoother in (online, batch):
        _chain(smoother, n, 0.1, 1e-3)
    keys = [X(k) for k in range(n)]
    got_online = online.finish(keys, [R(0)])
    got_batch = batch.finish(keys, [R(0)])
    expected = 1e-3 / np.sqrt(3.0)
    for got in (got_online, got_batch):
        assert abs(np.sqrt(got.covariances[R(0)][0, 0]) - expected) < 1e-6 * expected
    # the last pose: a random walk of n-1 steps of σ 1 mm from the prior's 1 mm
    sigma_x = np.sqrt(got_online.covariances[X(n - 1)][3, 3])
    assert abs(sigma_x - 1e-3 * np.sqrt(n)) < 1e-3 * 1e-3 * np.sqrt(n)


def test_an_unconstrained_variable_is_one_line_naming_it() -> None:
    """gtsam's indeterminate-system message runs over a dozen lines; the error is one, with the key."""
    batch = BatchSmoother(1.0)
    _chain(batch, 2, 0.1, 1e-3)
    values, factors = gtsam.Values(), gtsam.NonlinearFactorGraph()
    values.insert(X(2), gtsam.Pose3())
    # a prior on its position only: its rotation is left free
    position_only = gtsam.noiseModel.Diagonal.Precisions(np.r_[np.zeros(3), np.ones(3)])
    factors.add(gtsam.PriorFactorPose3(X(2), gtsam.Pose3(), position_only))
    batch.add(factors, values, {X(2): 0.2})
    with pytest.raises(EstimationError) as err:
        batch.finish([X(0), X(1), X(2)])
    message = str(err.value)
    assert message.startswith("batch optimisation: Indeterminate linear system")
    assert "\n" not in message and "x2" in message and "Thrown when" not in message
