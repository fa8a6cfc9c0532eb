"""The ring keyframe's warm-started cylinder fit: the same minimum and covariance as fit_cylinder."""

from __future__ import annotations

import numpy as np
import pytest

from pipeslam.cylinder import fit_cylinder
from pipeslam.errors import EstimationError, InputError
from pipeslam.frontend.ring_keyframe_fit import fit_ring_keyframe

RADIUS_M = 0.059


def _wall(
    rng: np.random.Generator, n: int, sigma: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points on a tilted, offset cylinder (axis point, direction) with per-point radial noise."""
    d = np.array([1.0, 0.02, -0.03])
    d /= np.linalg.norm(d)
    p0 = np.array([0.0, 0.004, -0.006])
    e1 = np.cross(d, [0.0, 0.0, 1.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(d, e1)
    s = rng.uniform(-0.03, 0.03, n)
    phi = rng.uniform(0.0, 2.0 * np.pi, n)
    radial = np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2
    points = p0 + s[:, None] * d + (RADIUS_M + rng.normal(0.0, 1.0, n) * sigma)[:, None] * radial
    return points, p0, d


def test_same_minimum_and_covariance_as_fit_cylinder() -> None:
    rng = np.random.default_rng(31)
    sigma = rng.uniform(5e-5, 2e-4, 1500)
    points, p0, d = _wall(rng, 1500, sigma)
    points[:40] = p0 + 0.8 * (points[:40] - p0)  # some debris, 12 mm proud of the wall
    start = (p0 + np.array([0.0, 0.002, 0.001]), d + np.array([0.0, 0.01, 0.0]), RADIUS_M + 0.001)
    fast = fit_ring_keyframe(points, sigma, *start)
    ref = fit_cylinder(points, sigmas=sigma, init=start)
    assert fast.converged
    assert not fast.inliers[:40].any()
    np.testing.assert_array_equal(fast.inliers, ref.inliers)
    assert fast.radius_m == pytest.approx(ref.radius_m, abs=1e-8)
    assert abs(abs(fast.direction @ ref.direction) - 1.0) < 1e-10
    np.testing.assert_allclose(fast.point, ref.point, atol=1e-7)
    np.testing.assert_allclose(fast.covariance, ref.covariance, rtol=1e-3, atol=1e-14)
    assert fast.sigma0_m == pytest.approx(ref.sigma0_m, rel=1e-6)
    # and within its own 4σ of the truth
    assert abs(fast.radius_m - RADIUS_M) < 4 * fast.radius_sigma_m


def test_too_few_points_or_bad_sigmas_raise() -> None:
    rng = np.random.default_rng(32)
    points, p0, d = _wall(rng, 20, np.full(20, 1e-4))
    with pytest.raises(EstimationError, match="only 20 inliers; need 30"):
        fit_ring_keyframe(points, np.full(20, 1e-4), p0, d, RADIUS_M)
    with pytest.raises(InputError, match=r"sigmas \(N,\) > 0 expected"):
        fit_ring_keyframe(points, np.zeros(20), p0, d, RADIUS_M)
