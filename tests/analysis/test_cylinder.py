"""Cylinder fits on synthetic cylinders: exact recovery, bias, clutter, the paper's σ0."""

from __future__ import annotations

import numpy as np
import pytest

from pipeslam.cylinder import (
    CylinderFit,
    axis_frame,
    cylinder_residuals,
    fit_cylinder,
    fit_cylinder_paper,
)
from pipeslam.errors import EstimationError, InputError


def sample_cylinder(rng, n, point, direction, radius, length=2.0, noise_m=0.0, arc_deg=360.0):
    """Points on a cylinder (axis frame from ``axis_frame``), radial Gaussian noise."""
    T = axis_frame(point, direction)
    t = rng.uniform(-length / 2, length / 2, n)
    a = rng.uniform(0.0, np.radians(arc_deg), n)
    r = radius + noise_m * rng.standard_normal(n)
    local = np.column_stack([t, r * np.cos(a), r * np.sin(a)])
    return local @ T[:3, :3].T + T[:3, 3]


def axis_angle_deg(a, b):
    c = abs(np.dot(a, b)) / np.linalg.norm(a) / np.linalg.norm(b)
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


def axis_distance(fit: CylinderFit, point, direction):
    """Distance of the true axis line from the fitted axis point."""
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    return np.linalg.norm(np.cross(fit.point - np.asarray(point, float), d))


DIRECTIONS = [(1, 0, 0), (0, 1, 0), (0, 0, 1), (1, -2, 3), (-0.3, 0.2, -1.0)]


@pytest.mark.parametrize("direction", DIRECTIONS)
def test_exact_recovery_without_noise_any_direction(direction):
    rng = np.random.default_rng(11)
    point, radius = np.array([1.5, -2.0, 0.7]), 0.3
    pts = sample_cylinder(rng, 2000, point, direction, radius)
    fit = fit_cylinder(pts)
    assert fit.converged
    assert fit.radius_m == pytest.approx(radius, abs=1e-9)
    assert axis_angle_deg(fit.direction, direction) < 1e-6
    assert axis_distance(fit, point, direction) < 1e-9
    assert np.linalg.norm(fit.direction) == pytest.approx(1.0, abs=1e-12)
    assert fit.inliers.all()
    # the axis point is the one nearest the points' centroid
    assert abs((pts.mean(axis=0) - fit.point) @ fit.direction) < 1e-9


def test_half_arc_of_a_pipe_is_recovered():
    """A scan sees only part of the wall (e.g. the bottom half under water)."""
    rng = np.random.default_rng(5)
    point, direction, radius = np.zeros(3), np.array([1.0, 0.1, -0.05]), 0.15
    pts = sample_cylinder(rng, 3000, point, direction, radius, arc_deg=180.0, noise_m=0.0005)
    fit = fit_cylinder(pts)
    assert fit.radius_m == pytest.approx(radius, abs=4 * fit.radius_sigma_m + 1e-6)
    assert axis_angle_deg(fit.direction, direction) < 0.2


def test_radius_is_unbiased_with_noise():
    rng = np.random.default_rng(7)
    radius, noise = 0.225, 0.01
    errors, sigmas = [], []
    for _ in range(20):
        pts = sample_cylinder(rng, 1500, [0, 0, 0], [1, 0.2, 0.1], radius, noise_m=noise)
        fit = fit_cylinder(pts)
        errors.append(fit.radius_m - radius)
        sigmas.append(fit.radius_sigma_m)
    errors = np.asarray(errors)
    standard_error = np.mean(sigmas) / np.sqrt(len(errors))
    assert abs(errors.mean()) < 3 * standard_error
    assert np.mean(sigmas) < 0.05 * noise  # 1500 points: σ_R ≈ noise/√n


def test_twenty_percent_clutter_is_rejected():
    rng = np.random.default_rng(3)
    point, direction, radius = np.array([2.0, 1.0, 0.0]), np.array([0.3, 1.0, 0.2]), 0.15
    wall = sample_cylinder(rng, 2400, point, direction, radius, length=1.5, noise_m=0.002)
    clutter = point + rng.uniform(-0.4, 0.4, size=(600, 3))
    fit = fit_cylinder(np.vstack([wall, clutter]))
    assert fit.radius_m == pytest.approx(radius, abs=1e-3)
    assert axis_angle_deg(fit.direction, direction) < 0.5
    assert axis_distance(fit, point, direction) < 1e-3
    assert fit.inliers[:2400].mean() > 0.97
    assert fit.inliers[2400:].mean() < 0.1
    assert fit.sigma0_m == pytest.approx(0.002, rel=0.15)


def test_paper_fit_reproduces_sigma0_and_covariance_definitions():
    rng = np.random.default_rng(2)
    pts = sample_cylinder(rng, 800, [0.0, 0.1, -0.2], [1.0, 0.05, 0.02], 0.25, noise_m=0.003)
    fit = fit_cylinder_paper(pts)
    assert fit.converged
    e = cylinder_residuals(pts, fit.point, fit.direction, fit.radius_m)
    assert fit.sigma0_m == pytest.approx(np.sqrt(np.sum(e**2) / (len(pts) - 5)), rel=1e-12)
    assert fit.rmse_m == pytest.approx(np.sqrt(np.mean(e**2)), rel=1e-12)
    # covariance = σ0² (JᵀJ)⁻¹ with J by central differences of the paper's parametrisation
    T = fit.T_world_fit
    x_fixed = T[0, 3]

    def residuals(x):
        y0, z0, r, phi, theta = x
        d = np.array([np.cos(phi) * np.cos(theta), np.sin(phi) * np.cos(theta), np.sin(theta)])
        return cylinder_residuals(pts, [x_fixed, y0, z0], d, r)

    d = fit.direction
    p0 = fit.point + ((x_fixed - fit.point[0]) / d[0]) * d
    x = np.array([p0[1], p0[2], fit.radius_m, np.arctan2(d[1], d[0]), np.arcsin(d[2])])
    assert np.abs(residuals(x) - e).max() < 1e-12
    h = 1e-6
    J = np.column_stack(
        [(residuals(x + h * s) - residuals(x - h * s)) / (2 * h) for s in np.eye(5)]
    )
    expected = fit.sigma0_m**2 * np.linalg.inv(J.T @ J)
    np.testing.assert_allclose(fit.covariance, expected, rtol=1e-5)
    assert fit.radius_sigma_m == pytest.approx(np.sqrt(expected[2, 2]), rel=1e-5)
    assert fit.diameter_precision_2sigma_m == pytest.approx(4 * fit.radius_sigma_m)


def test_paper_and_robust_fits_agree_on_a_clean_pipe_along_x():
    rng = np.random.default_rng(4)
    pts = sample_cylinder(rng, 1500, [0, 0, 0], [1, 0.02, -0.01], 0.2, noise_m=0.002)
    paper, robust = fit_cylinder_paper(pts), fit_cylinder(pts, robust=False)
    assert paper.radius_m == pytest.approx(robust.radius_m, abs=1e-9)
    assert paper.sigma0_m == pytest.approx(robust.sigma0_m, rel=1e-6)
    assert paper.radius_sigma_m == pytest.approx(robust.radius_sigma_m, rel=1e-4)
    assert axis_angle_deg(paper.direction, robust.direction) < 1e-6


def test_init_is_used_and_weights_of_zero_drop_points():
    rng = np.random.default_rng(8)
    pts = sample_cylinder(rng, 500, [0, 0, 0], [0, 0, 1], 0.1, noise_m=0.001)
    bad = np.vstack([pts, [[0.5, 0.5, 0.0]] * 50])
    weights = np.r_[np.ones(500), np.zeros(50)]
    fit = fit_cylinder(bad, weights=weights, init=([0.01, 0, 0], [0.1, 0, 1], 0.12), robust=False)
    assert fit.radius_m == pytest.approx(0.1, abs=5e-4)
    assert not fit.inliers[500:].any()


def test_errors_name_the_problem():
    rng = np.random.default_rng(0)
    pts = sample_cylinder(rng, 300, [0, 0, 0], [1, 0, 0], 0.1)
    with pytest.raises(InputError, match=r"shape \(N, 3\), got \(300, 2\)"):
        fit_cylinder(pts[:, :2])
    with pytest.raises(InputError, match="at least 10 points, got 4"):
        fit_cylinder(pts[:4])
    with pytest.raises(InputError, match="NaN or inf"):
        fit_cylinder(np.vstack([pts, [[np.nan, 0, 0]]]))
    with pytest.raises(InputError, match=r"sigmas must be finite, > 0 and of shape \(300,\)"):
        fit_cylinder(pts, sigmas=np.ones(299))
    with pytest.raises(EstimationError, match="no cylinder hypothesis within the radius range"):
        fit_cylinder(pts, radius_range=(5.0, 6.0))
    with pytest.raises(EstimationError, match=r"outside the radius range \[0\.05, 0\.09\]"):
        fit_cylinder(pts, init=([0, 0, 0], [1, 0, 0], 0.08), radius_range=(0.05, 0.09))
