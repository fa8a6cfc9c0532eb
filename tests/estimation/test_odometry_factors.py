"""The wheel-inertial factors: a wobbling base must not shrink the encoder's scale; a drifting heading is not claimed."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest
from pipeslam.factors.keys import C, X

from pipeslam.config import EstimatorConfig
from pipeslam.estimation.odometry_factors import add_first_keyframe, add_wheel_inertial


def _scale_after_straight_run(est: EstimatorConfig, n: int = 1700, step: float = 0.057, wobble_deg: float = 0.3) -> float:
    """Batch estimate of the encoder scale ``C(0)[0]`` after ``n`` steps along a pipe that fixes only y and z.

    The base's yaw and pitch wobble by ``wobble_deg`` (rms, per keyframe) about
    the pipe's axis while it moves straight along it, as a crawler on uneven
    wheels does: each step's true lateral and vertical motion in the base frame
    is ``−α·step``, which the encoder's non-holonomic terms see as residual.
    The orientations are known (the IMU and fits), the wall holds the positions
    across the axis to 0.2 mm, nothing sees along it: the scale is left to its
    prior, and the truth is 1.
    """
    rng = np.random.default_rng(3)
    rotations = [gtsam.Rot3.Expmap(np.concatenate([[0.0], rng.normal(0.0, np.radians(wobble_deg), 2)])) for _ in range(n + 1)]
    truth = [gtsam.Pose3(rotations[k], [k * step, 0.0, 0.0]) for k in range(n + 1)]
    graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
    add_first_keyframe(graph, values, est, truth[0].matrix(), 0.0)
    values.insert(X(0), truth[0])
    rotation_noise = gtsam.noiseModel.Isotropic.Sigma(3, np.radians(0.01))
    wall_noise = gtsam.noiseModel.Diagonal.Sigmas([1e3, 2e-4, 2e-4])
    for k in range(1, n + 1):
        T_rel = np.eye(4)  # the dead reckoning: the gyro's rotation, the wheel distance along base x
        T_rel[:3, :3] = (rotations[k - 1].inverse() * rotations[k]).matrix()
        T_rel[0, 3] = step
        add_wheel_inertial(graph, est, k, truth[k - 1].matrix(), T_rel, step, 1.0)
        graph.add(gtsam.PoseRotationPrior3D(X(k), rotations[k], rotation_noise))
        graph.add(gtsam.PoseTranslationPrior3D(X(k), gtsam.Point3(k * step, 0.0, 0.0), wall_noise))
        values.insert(X(k), truth[k])
    result = gtsam.LevenbergMarquardtOptimizer(graph, values).optimize()
    return float(result.atVector(C(0))[0])


def test_a_wobbling_base_leaves_the_unobserved_scale_at_its_prior() -> None:
    """With the default non-holonomic σ the joint optimum keeps the scale within 0.5 %.

    The pull is the joint MAP's: shrinking every step shrinks each step's
    ``(α·step)²`` across-travel cost, and 1700 steps outvote the scale's 2 %
    prior.  It grows as ``1/σ_nh²``: ``nonholonomic_sigma_rel`` 0.02 (the
    default until session 10) shrinks the scale by about 4 % here, and on a
    simulated 100 m ring mission it pulled batch and online 273 mm apart.
    """
    scale = _scale_after_straight_run(EstimatorConfig())
    assert scale == pytest.approx(1.0, abs=0.005)


def test_the_pull_is_the_non_holonomic_terms() -> None:
    """The same run with a tight non-holonomic σ shrinks the scale: the test above can fail."""
    tight = _scale_after_straight_run(EstimatorConfig(nonholonomic_sigma_rel=0.02))
    default = _scale_after_straight_run(EstimatorConfig())
    assert tight < 0.99
    assert abs(default - 1.0) < abs(tight - 1.0) / 4


def _heading_z_after_drift(
    est: EstimatorConfig, rate_deg_per_min: float, minutes: float = 3.0, interval_s: float = 1.0
) -> float:
    """Heading error over its marginal σ at the end of a drive whose orientation filter drifts steadily.

    Only the wheel-inertial factors and the first pose's prior: nothing else
    sees the heading, so its σ must cover the filter's drift, a trend here.
    """
    n = int(minutes * 60.0 / interval_s)
    drift = np.radians(rate_deg_per_min) / 60.0 * interval_s  # rad per step, always the same way
    graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
    T = np.eye(4)
    add_first_keyframe(graph, values, est, T, 0.0)
    values.insert(X(0), gtsam.Pose3(T))
    T_rel = np.eye(4)
    T_rel[:3, :3] = gtsam.Rot3.Rz(drift).matrix()  # the truth goes straight; the filter turns
    T_rel[0, 3] = 0.05
    for k in range(1, n + 1):
        T_init, _ = add_wheel_inertial(graph, est, k, values.atPose3(X(k - 1)).matrix(), T_rel, 0.05, interval_s)
        values.insert(X(k), gtsam.Pose3(T_init))
    result = gtsam.LevenbergMarquardtOptimizer(graph, values).optimize()
    yaw_error = result.atPose3(X(n)).rotation().yaw()
    sigma = np.sqrt(gtsam.Marginals(graph, result).marginalCovariance(X(n))[2, 2])
    return float(yaw_error / sigma)


def test_the_heading_sigma_covers_the_orientation_filters_drift() -> None:
    """3 min of a steady drift at the configured rate stays inside 2σ; without the model it does not."""
    est = EstimatorConfig()
    rate = est.heading_drift_deg_per_min
    assert abs(_heading_z_after_drift(est, rate)) < 2.0
    assert abs(_heading_z_after_drift(EstimatorConfig(heading_drift_deg_per_min=0.0), rate)) > 3.0
