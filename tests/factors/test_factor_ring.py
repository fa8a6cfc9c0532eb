"""Ring factor: wall-normal sigmas from 3×3 covariances, honest residuals in a batch."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest
from pipe_problem import make_problem
from pipeslam.factors import A, R, X, make_ring_factor, ring_point_sigmas
from pipeslam.factors.ring import ring_point_sigmas_rank1

from pipeslam.errors import InputError


def test_sigma_is_covariance_along_wall_normal() -> None:
    cov = np.tile(np.diag([4e-6, 9e-6, 16e-6]), (3, 1, 1))
    pts = np.array([[0.5, 0.3, 0.0], [1.0, 0.0, -0.3], [0.2, 0.3, 0.3]])
    np.testing.assert_allclose(
        ring_point_sigmas(pts, cov), [3e-3, 4e-3, np.sqrt((9e-6 + 16e-6) / 2)], rtol=1e-12
    )
    # Axis along base y: the wall normal of a point beside it is base x.
    T_base_axis = gtsam.Pose3(gtsam.Rot3.Rz(np.pi / 2), np.zeros(3))
    got = ring_point_sigmas(np.array([[0.3, 2.0, 0.0]]), cov[:1], T_base_axis)
    np.testing.assert_allclose(got, [2e-3], rtol=1e-12)


def test_sigmas_are_frame_invariant() -> None:
    rng = np.random.default_rng(41)
    pts = rng.normal(size=(20, 3))
    L = rng.normal(size=(20, 3, 3)) * 1e-3
    cov = L @ np.swapaxes(L, 1, 2)
    T = gtsam.Pose3(gtsam.Rot3.Expmap(rng.normal(size=3)), rng.normal(size=3))
    M = T.matrix()
    pts2 = pts @ M[:3, :3].T + M[:3, 3]
    cov2 = M[:3, :3] @ cov @ M[:3, :3].T
    np.testing.assert_allclose(
        ring_point_sigmas(pts2, cov2, T), ring_point_sigmas(pts, cov), rtol=1e-10
    )


def test_rank1_sigmas_equal_the_full_covariance_ones() -> None:
    """σᵢ from gradients gᵢ equals √(nᵀΣn) with Σ = σ_rc²·g gᵀ, with and without an axis guess."""
    rng = np.random.default_rng(42)
    pts = rng.normal(size=(50, 3))
    g = rng.normal(size=(50, 3)) * 1e-3
    sigma_rc = 0.3
    cov = sigma_rc**2 * g[:, :, None] * g[:, None, :]
    T = gtsam.Pose3(gtsam.Rot3.Expmap(rng.normal(size=3) * 0.2), rng.normal(size=3) * 0.01)
    for guess in (None, T):
        np.testing.assert_allclose(
            ring_point_sigmas_rank1(pts, g, sigma_rc, guess, min_sigma_m=1e-9),
            ring_point_sigmas(pts, cov, guess, min_sigma_m=1e-9),
            rtol=1e-10,
        )
    # a gradient along the wall (normal component 0) gets the floor
    flat = ring_point_sigmas_rank1(
        np.array([[0.1, 0.05, 0.0]]), np.array([[1e-3, 0.0, 0.0]]), sigma_rc
    )
    np.testing.assert_allclose(flat, [1e-5])
    with pytest.raises(InputError, match=r"ring points_base \(N, 3\) and gradients_base \(N, 3\)"):
        ring_point_sigmas_rank1(np.ones((3, 3)), np.ones((2, 3)), sigma_rc)


def test_shape_mismatch_and_axis_points_are_rejected() -> None:
    with pytest.raises(InputError, match=r"ring points_base \(N, 3\) and covariances_base"):
        ring_point_sigmas(np.ones((3, 3)), np.ones((2, 3, 3)))
    with pytest.raises(InputError, match="point on the pipe axis"):
        ring_point_sigmas(np.array([[1.0, 0.0, 0.0]]), np.eye(3)[None])


def _rings(rng, T_map_axis, T_map_base, radius, n, sigma_range, sigma_perp):
    """A keyframe's n ring points on rings 0.2, 0.3, 0.4 m ahead (one ring leaves the tilt
    of the pose to the axis nearly unobserved); errors along each ray from the base origin."""
    x = T_map_axis.transformTo(T_map_base.translation())[0] + np.repeat([0.2, 0.3, 0.4], n // 3)
    th = np.tile(np.linspace(-np.pi, np.pi, n // 3, endpoint=False), 3)
    q = np.column_stack([x, radius * np.cos(th), radius * np.sin(th)])
    p = np.array([T_map_base.transformTo(T_map_axis.transformFrom(qi)) for qi in q])
    u = p / np.linalg.norm(p, axis=1, keepdims=True)
    uu = u[:, :, None] * u[:, None, :]
    cov = sigma_range**2 * uu + sigma_perp**2 * np.eye(3)
    noisy = p + u * rng.normal(0.0, sigma_range, (n, 1)) + rng.normal(0.0, sigma_perp, (n, 3))
    return noisy, cov


@pytest.mark.parametrize("seed", [3, 4])
def test_ring_batch_recovers_radius_with_unit_residuals(seed: int) -> None:
    p = make_problem(seed)
    rng = np.random.default_rng(seed + 100)
    g = gtsam.NonlinearFactorGraph(p.base)
    rings = []
    n = 360
    for k, T in enumerate(p.poses):
        pts, cov = _rings(rng, p.T_map_axis, T, p.radius, n, 3e-3, 2e-4)
        guess = p.initial.atPose3(X(k)).between(p.initial.atPose3(A(0)))
        f = make_ring_factor(X(k), A(0), R(0), pts, cov, T_base_axis=guess)
        g.add(f)
        rings.append(f)
    result = gtsam.LevenbergMarquardtOptimizer(g, p.initial).optimize()
    sigma_r = float(np.sqrt(gtsam.Marginals(g, result).marginalCovariance(R(0))[0, 0]))
    assert abs(float(result.atVector(R(0))[0]) - p.radius) < 2.0 * sigma_r
    chi2 = sum(float(np.sum(f.whitenedError(result) ** 2)) for f in rings)
    dof = n * len(rings)
    assert abs(chi2 / dof - 1.0) < 4.0 * np.sqrt(2.0 / dof)
