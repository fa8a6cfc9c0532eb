"""A small synthetic straight-pipe problem shared by the cylinder and ring tests."""

from __future__ import annotations

from dataclasses import dataclass

import gtsam
import numpy as np
from factor_checks import wall_points_base
from pipeslam.factors import (
    A,
    AxisFit,
    R,
    X,
    make_attitude_factor,
    make_axis_fit_factors,
    make_axis_gauge_factor,
    make_cylinder_factor,
    make_encoder_factor,
)


@dataclass
class PipeProblem:
    T_map_axis: gtsam.Pose3
    radius: float
    poses: list[gtsam.Pose3]
    points_base: list[np.ndarray]
    sigma_m: float
    base: gtsam.NonlinearFactorGraph  # prior, encoder, attitude, axis gauge
    initial: gtsam.Values


def make_problem(
    seed: int,
    n_poses: int = 5,
    n_points: int = 300,
    radius: float = 0.3,
    initial_radius: float = 0.45,
    sigma_m: float = 0.005,
) -> PipeProblem:
    """Robot low in a tilted straight pipe; encoder, attitude and one anchor prior."""
    rng = np.random.default_rng(seed)
    T_map_axis = gtsam.Pose3(gtsam.Rot3.Ypr(0.2, -0.03, 0.0), np.array([0.3, -0.1, 0.05]))
    poses = []
    for k in range(n_poses):
        local = gtsam.Pose3(
            gtsam.Rot3.Expmap(rng.normal(0.0, 0.02, 3)),
            np.array([0.4 * k, 0.02, -radius + 0.15]),
        )
        poses.append(T_map_axis.compose(local))
    points = [wall_points_base(rng, T_map_axis, radius, T, n_points, sigma_m) for T in poses]
    g = gtsam.NonlinearFactorGraph()
    g.add(gtsam.PriorFactorPose3(X(0), poses[0], gtsam.noiseModel.Isotropic.Sigma(6, 1e-3)))
    for k, T in enumerate(poses):
        up_base = T.rotation().unrotate(np.array([0.0, 0.0, 1.0]))
        g.add(make_attitude_factor(X(k), up_base + rng.normal(0.0, 0.002, 3), 0.003))
        if k:
            t_meas = poses[k - 1].between(T).translation() + rng.normal(0.0, 0.002, 3)
            g.add(make_encoder_factor(X(k - 1), X(k), 0.0, [0.003] * 3, t_meas=t_meas))
    v = gtsam.Values()
    for k, T in enumerate(poses):
        v.insert(X(k), T.compose(gtsam.Pose3.Expmap(rng.normal(0.0, 0.01, 6))))
    A0 = T_map_axis.compose(gtsam.Pose3.Expmap(rng.normal(0.0, 0.02, 6)))
    v.insert(A(0), A0)
    v.insert(R(0), np.array([initial_radius]))
    g.add(make_axis_gauge_factor(A(0), A0))
    return PipeProblem(T_map_axis, radius, poses, points, sigma_m, g, v)


def solve_custom(
    p: PipeProblem, values: gtsam.Values | None = None
) -> tuple[gtsam.Values, gtsam.Marginals]:
    g = gtsam.NonlinearFactorGraph(p.base)
    for k, pts in enumerate(p.points_base):
        g.add(make_cylinder_factor(X(k), A(0), R(0), pts, p.sigma_m))
    result = gtsam.LevenbergMarquardtOptimizer(g, values or p.initial).optimize()
    return result, gtsam.Marginals(g, result)


def local_fit(points_base: np.ndarray, sigma_m: float, radius_guess: float) -> AxisFit:
    """One keyframe's axis and radius in its base frame, by the cylinder factor itself."""
    g = gtsam.NonlinearFactorGraph()
    g.add(gtsam.PriorFactorPose3(X(0), gtsam.Pose3(), gtsam.noiseModel.Isotropic.Sigma(6, 1e-9)))
    g.add(make_cylinder_factor(X(0), A(0), R(0), points_base, sigma_m))
    A0 = gtsam.Pose3(gtsam.Rot3(), np.array([points_base[:, 0].mean(), 0.0, 0.0]))
    g.add(make_axis_gauge_factor(A(0), A0))
    v = gtsam.Values()
    v.insert(X(0), gtsam.Pose3())
    v.insert(A(0), A0)
    v.insert(R(0), np.array([radius_guess]))
    result = gtsam.LevenbergMarquardtOptimizer(g, v).optimize()
    m = gtsam.Marginals(g, result)
    cov_a = m.marginalCovariance(A(0))
    T = result.atPose3(A(0))
    return AxisFit(
        direction_base=T.rotation().matrix()[:, 0],
        point_base=T.translation(),
        radius_m=float(result.atVector(R(0))[0]),
        sigma_direction_rad=float(np.sqrt(np.mean(np.diag(cov_a)[1:3]))),
        sigma_offset_m=float(np.sqrt(np.mean(np.diag(cov_a)[4:6]))),
        sigma_radius_m=float(np.sqrt(m.marginalCovariance(R(0))[0, 0])),
    )


def solve_builtin(p: PipeProblem, rounds: int = 3) -> tuple[gtsam.Values, gtsam.Marginals]:
    """Same problem with each keyframe's local axis fit as built-in factors, refreshed per round."""
    fits = [local_fit(pts, p.sigma_m, float(p.initial.atVector(R(0))[0])) for pts in p.points_base]
    values = p.initial
    for _ in range(rounds):
        g = gtsam.NonlinearFactorGraph(p.base)
        for k, fit in enumerate(fits):
            for f in make_axis_fit_factors(X(k), A(0), R(0), fit, values):
                g.add(f)
        values = gtsam.LevenbergMarquardtOptimizer(g, values).optimize()
    return values, gtsam.Marginals(g, values)
