"""Cylinder factor: closed-form error, batch recovery of the radius, built-in formulation."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest
from factor_checks import random_pose, wall_points_base
from pipe_problem import make_problem, solve_builtin, solve_custom
from pipeslam.factors import A, R, X, axis_measurement, make_cylinder_factor

from pipeslam.errors import InputError


def _values(T_x: gtsam.Pose3, T_a: gtsam.Pose3, r: float) -> gtsam.Values:
    v = gtsam.Values()
    v.insert(X(0), T_x)
    v.insert(A(0), T_a)
    v.insert(R(0), np.array([r]))
    return v


def test_error_is_radial_distance_minus_radius() -> None:
    rng = np.random.default_rng(31)
    T_x, T_a = random_pose(rng), random_pose(rng)
    pts = wall_points_base(rng, T_a, 0.5, T_x, 50)  # exactly on a 0.5 m cylinder
    f = make_cylinder_factor(X(0), A(0), R(0), pts, 0.01)
    np.testing.assert_allclose(f.unwhitenedError(_values(T_x, T_a, 0.4)), 0.1, atol=1e-12)
    np.testing.assert_allclose(f.unwhitenedError(_values(T_x, T_a, 0.5)), 0.0, atol=1e-12)
    np.testing.assert_allclose(f.whitenedError(_values(T_x, T_a, 0.4)), 10.0, rtol=1e-10)


def test_bad_points_and_sigmas_are_rejected() -> None:
    with pytest.raises(InputError, match=r"cylinder points_base must be finite \(N, 3\)"):
        make_cylinder_factor(X(0), A(0), R(0), np.zeros((4, 2)), 0.01)
    with pytest.raises(InputError, match=r"cylinder sigmas_m must be a scalar or shape \(4,\)"):
        make_cylinder_factor(X(0), A(0), R(0), np.ones((4, 3)), [0.01, 0.01])


@pytest.mark.parametrize("seed", [1, 2])
def test_batch_recovers_radius_and_ignores_initial_radius(seed: int) -> None:
    p = make_problem(seed, initial_radius=0.45)
    result, marginals = solve_custom(p)
    r = float(result.atVector(R(0))[0])
    sigma_r = float(np.sqrt(marginals.marginalCovariance(R(0))[0, 0]))
    assert abs(r - p.radius) < 2.0 * sigma_r
    assert sigma_r < 0.2 * p.sigma_m  # many points: far better than one point's sigma
    for k, T in enumerate(p.poses):
        err = result.atPose3(X(k)).translation() - T.translation()
        sig = np.sqrt(np.diag(marginals.marginalCovariance(X(k)))[3:])
        assert np.all(np.abs(T.rotation().unrotate(err)) < 4.0 * sig + 1e-9)
    low, _ = solve_custom(make_problem(seed, initial_radius=0.2))
    assert abs(float(low.atVector(R(0))[0]) - r) < 1e-3 * sigma_r


@pytest.mark.parametrize("seed", [1, 2])
def test_builtin_axis_fit_formulation_matches_custom(seed: int) -> None:
    p = make_problem(seed)
    custom, m_c = solve_custom(p)
    builtin, _ = solve_builtin(p)
    sigma_r = float(np.sqrt(m_c.marginalCovariance(R(0))[0, 0]))
    r_c, r_b = float(custom.atVector(R(0))[0]), float(builtin.atVector(R(0))[0])
    assert abs(r_b - r_c) < 0.1 * sigma_r
    cov_a = m_c.marginalCovariance(A(0))
    d_c = custom.atPose3(A(0)).rotation().matrix()[:, 0]
    d_b = builtin.atPose3(A(0)).rotation().matrix()[:, 0]
    angle = np.arctan2(np.linalg.norm(np.cross(d_c, d_b)), d_c @ d_b)
    assert angle < 0.1 * np.sqrt(cov_a[1, 1] + cov_a[2, 2])
    for k in range(len(p.poses)):
        diff = builtin.atPose3(X(k)).translation() - custom.atPose3(X(k)).translation()
        sig = np.sqrt(np.diag(m_c.marginalCovariance(X(k)))[3:])
        assert np.linalg.norm(diff) < 0.1 * sig.min()


def test_axis_measurement_leaves_no_free_residual() -> None:
    rng = np.random.default_rng(33)
    for _ in range(5):
        current = random_pose(rng)
        direction = rng.normal(size=3)
        point = rng.normal(size=3)
        meas = axis_measurement(direction, point, current)
        rel = meas.between(current)
        assert abs(gtsam.Pose3.Logmap(rel)[0]) < 1e-9  # no roll about the axis
        assert abs(rel.translation()[0]) < 1e-9  # no axial offset
        d = meas.rotation().matrix()[:, 0]
        assert abs(abs(d @ direction) / np.linalg.norm(direction) - 1.0) < 1e-12
        assert np.linalg.norm(np.cross(meas.translation() - point, d)) < 1e-9


def test_radius_marginal_sigma_is_honest_over_seeds() -> None:
    """z = (r̂ − r)/σ̂ over 16 independent missions has mean ≈ 0 and spread ≈ 1."""
    z = []
    for seed in range(100, 116):
        p = make_problem(seed, n_poses=4, n_points=150)
        result, marginals = solve_custom(p)
        sigma_r = np.sqrt(marginals.marginalCovariance(R(0))[0, 0])
        z.append((float(result.atVector(R(0))[0]) - p.radius) / sigma_r)
    assert abs(np.mean(z)) < 3.0 / np.sqrt(len(z))
    assert 0.5 < np.std(z) < 1.5


def _with_deposit(p, rng: np.random.Generator, fraction: float = 0.1) -> list[np.ndarray]:
    """Replace a fraction of each keyframe's wall points by points 6 cm inside the wall."""
    out = []
    for T, pts in zip(p.poses, p.points_base, strict=True):
        k = int(fraction * len(pts))
        inner = wall_points_base(rng, p.T_map_axis, p.radius - 0.06, T, k, p.sigma_m)
        out.append(np.vstack([inner, pts[k:]]))
    return out


@pytest.mark.parametrize("seed", [1, 2])
def test_per_point_kernel_limits_the_pull_of_deposit_points(seed: int) -> None:
    """From a fit-like initial radius, Cauchy/Huber per-point kernels cut the radius bias."""
    p = make_problem(seed, initial_radius=0.31)
    points = _with_deposit(p, np.random.default_rng(seed + 7))
    params = gtsam.LevenbergMarquardtParams()
    params.setDiagonalDamping(True)  # the point Hessian is ~1e7: plain λ·I damping stalls
    params.setlambdaUpperBound(1e10)
    bias = {}
    for kernel in ("none", "huber", "cauchy"):
        g = gtsam.NonlinearFactorGraph(p.base)
        for k, pts in enumerate(points):
            g.add(make_cylinder_factor(X(k), A(0), R(0), pts, p.sigma_m, kernel=kernel))
        result = gtsam.LevenbergMarquardtOptimizer(g, p.initial, params).optimize()
        bias[kernel] = abs(float(result.atVector(R(0))[0]) - p.radius)
    assert bias["none"] > 3e-3  # ~10 % of points 6 cm in drag a plain fit by millimetres
    assert bias["huber"] < 0.4 * bias["none"]
    assert bias["cauchy"] < 0.15 * bias["none"]  # weight 1/(1 + (12σ/3σ)²) ≈ 0.06 remains
