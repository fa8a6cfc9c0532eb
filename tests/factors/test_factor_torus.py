"""Torus (bend) factor: closed-form error, numerical Jacobians, input checks, radius recovery."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest
from factor_checks import assert_jacobians_match, random_pose
from pipeslam.factors.keys import B, Q, X
from pipeslam.factors.torus import make_bend_gauge_factor, make_torus_factor

from pipeslam.errors import InputError


def _torus_points(rng: np.random.Generator, c: float, r: float, n: int) -> np.ndarray:
    """Points (n, 3) exactly on the torus in its bend frame, over a quarter bend."""
    u = rng.uniform(0.0, 0.5 * np.pi, n)
    v = rng.uniform(-np.pi, np.pi, n)
    return np.column_stack([(c + r * np.cos(v)) * np.cos(u), (c + r * np.cos(v)) * np.sin(u), r * np.sin(v)])


def _in_base(q_bend: np.ndarray, T_x: gtsam.Pose3, T_b: gtsam.Pose3) -> np.ndarray:
    M = np.linalg.inv(T_x.matrix()) @ T_b.matrix()
    return q_bend @ M[:3, :3].T + M[:3, 3]


def _values(T_x: gtsam.Pose3, T_b: gtsam.Pose3, c: float, r: float) -> gtsam.Values:
    v = gtsam.Values()
    v.insert(X(0), T_x)
    v.insert(B(0), T_b)
    v.insert(Q(0), np.array([c, r]))
    return v


def test_error_is_distance_to_the_torus_surface() -> None:
    rng = np.random.default_rng(5)
    T_x, T_b = random_pose(rng), random_pose(rng)
    pts = _in_base(_torus_points(rng, 0.18, 0.06, 40), T_x, T_b)
    f = make_torus_factor(X(0), B(0), Q(0), pts, 0.001)
    np.testing.assert_allclose(f.unwhitenedError(_values(T_x, T_b, 0.18, 0.06)), 0.0, atol=1e-12)
    np.testing.assert_allclose(f.unwhitenedError(_values(T_x, T_b, 0.18, 0.05)), 0.01, atol=1e-12)
    np.testing.assert_allclose(f.whitenedError(_values(T_x, T_b, 0.18, 0.05)), 10.0, rtol=1e-10)


@pytest.mark.parametrize(("seed", "kernel"), [(1, "none"), (2, "none"), (3, "huber"), (4, "cauchy")])
def test_jacobians_match_numerical_derivatives(seed: int, kernel: str) -> None:
    rng = np.random.default_rng(seed)
    T_x, T_b = random_pose(rng), random_pose(rng)
    q = _torus_points(rng, 0.2, 0.05, 30) + rng.normal(0.0, 0.01, (30, 3))  # off the surface
    f = make_torus_factor(X(0), B(0), Q(0), _in_base(q, T_x, T_b), rng.uniform(0.001, 0.003, 30),
                          kernel=kernel, kernel_width=2.0)  # type: ignore[arg-type]
    assert_jacobians_match(f, _values(T_x, T_b, 0.21, 0.048), rtol=1e-5)


def test_bad_points_and_sigmas_are_rejected() -> None:
    with pytest.raises(InputError, match=r"torus points_base must be finite \(N, 3\)"):
        make_torus_factor(X(0), B(0), Q(0), np.zeros((4, 2)), 0.01)
    with pytest.raises(InputError, match=r"torus sigmas_m must be a scalar or shape \(4,\)"):
        make_torus_factor(X(0), B(0), Q(0), np.ones((4, 3)), [0.01, 0.01])


def test_points_of_known_poses_recover_the_bend_within_their_noise() -> None:
    """Three keyframes along a 90° bend (poses fixed by priors): c and r come back within 4σ."""
    rng = np.random.default_rng(11)
    c, r, noise = 0.177, 0.059, 5e-5
    T_b = random_pose(rng, trans=0.5)
    graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
    for k, u0 in enumerate((0.2, 0.7, 1.2)):  # arc angles of the base poses (rad)
        T_x = T_b.compose(gtsam.Pose3(gtsam.Rot3.Rz(u0 + 0.5 * np.pi), np.array([c * np.cos(u0), c * np.sin(u0), 0])))
        u = rng.uniform(u0 + 0.3, u0 + 0.5, 300)  # rings ahead of the base
        v = rng.uniform(-np.pi, np.pi, 300)
        q = np.column_stack([(c + r * np.cos(v)) * np.cos(u), (c + r * np.cos(v)) * np.sin(u), r * np.sin(v)])
        pts = _in_base(q, T_x, T_b) + rng.normal(0.0, noise, (300, 3))
        graph.add(make_torus_factor(X(k), B(0), Q(0), pts, noise))
        graph.add(gtsam.PriorFactorPose3(X(k), T_x, gtsam.noiseModel.Isotropic.Sigma(6, 1e-7)))
        values.insert(X(k), T_x)
    start = T_b.compose(gtsam.Pose3.Expmap(np.array([0.01, -0.01, 0.02, 0.003, -0.002, 0.002])))
    graph.add(make_bend_gauge_factor(B(0), start, 0.1))
    values.insert(B(0), start)
    values.insert(Q(0), np.array([0.16, 0.055]))
    result = gtsam.GaussNewtonOptimizer(graph, values).optimize()
    sigma = np.sqrt(np.diag(gtsam.Marginals(graph, result).marginalCovariance(Q(0))))
    assert np.all(sigma < 1e-4)
    np.testing.assert_array_less(np.abs(result.atVector(Q(0)) - [c, r]), 4.0 * sigma)
