"""A keyframe's torus fit: a bend's radii from its wall points, none for a straight pipe."""

from __future__ import annotations

import numpy as np

from pipeslam.estimation.torus_fit import _jacobian, _residuals, fit_torus


def _bend_points(rng: np.random.Generator, c: float, r: float, noise: float, n: int) -> np.ndarray:
    """Wall points in a base frame at the bend's start (x along the incoming axis), turning to −y."""
    u = rng.uniform(0.0, 0.6, n)  # arc angle from the tangent point
    v = rng.uniform(-np.pi, np.pi, n)
    rho = c + r * np.cos(v)
    # bend frame: centre at (0, −c, 0) in base, normal −z; the base on the circle at angle 0
    x = rho * np.sin(u)
    y = -c + rho * np.cos(u)
    z = r * np.sin(v)
    return np.column_stack([x, y, z]) + rng.normal(0.0, noise, (n, 3))


def test_bend_radii_recovered_from_the_straight_axis_start() -> None:
    rng = np.random.default_rng(7)
    pts = _bend_points(rng, 0.177, 0.059, 5e-5, 600)
    fit = fit_torus(pts, np.full(600, 5e-5), axis=(np.zeros(3), np.array([1.0, 0.0, 0.0]), 0.06))
    assert fit is not None
    assert abs(fit.bend_radius_m - 0.177) < 5e-4
    assert abs(fit.radius_m - 0.059) < 5e-5
    assert 3e-5 < fit.sigma0_m < 8e-5
    np.testing.assert_allclose(fit.T_base_bend[:3, 3], [0.0, -0.177, 0.0], atol=1e-3)


def test_a_straight_pipe_is_not_a_bend() -> None:
    rng = np.random.default_rng(8)
    v = rng.uniform(-np.pi, np.pi, 600)
    pts = np.column_stack([rng.uniform(0.0, 0.1, 600), 0.059 * np.cos(v), 0.059 * np.sin(v)])
    fit = fit_torus(pts, np.full(600, 5e-5), axis=(np.zeros(3), np.array([1.0, 0.0, 0.0]), 0.059))
    assert fit is None or fit.bend_radius_m > 20 * fit.radius_m


def test_fit_jacobian_matches_central_differences() -> None:
    rng = np.random.default_rng(9)
    pts = _bend_points(rng, 0.2, 0.05, 0.003, 50)
    n0 = np.array([0.1, -0.2, 1.0]) / np.linalg.norm([0.1, -0.2, 1.0])
    e1 = np.cross(n0, [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n0, e1)
    params = np.array([0.01, -0.19, 0.005, 0.03, -0.02, 0.21, 0.048])
    h = 1e-7
    numeric = np.column_stack([
        (_residuals(params + h * e, pts, n0, e1, e2) - _residuals(params - h * e, pts, n0, e1, e2)) / (2 * h)
        for e in np.eye(7)
    ])
    np.testing.assert_allclose(_jacobian(params, pts, n0, e1, e2), numeric, atol=1e-6)


def test_a_fit_off_the_pipe_radius_is_not_a_bend() -> None:
    """The same bend seen with a straight axis of another radius: the 59 mm torus is refused."""
    rng = np.random.default_rng(10)
    pts = _bend_points(rng, 0.177, 0.059, 5e-5, 600)
    axis = (np.zeros(3), np.array([1.0, 0.0, 0.0]))
    assert fit_torus(pts, np.full(600, 5e-5), axis=(*axis, 0.059)) is not None
    assert fit_torus(pts, np.full(600, 5e-5), axis=(*axis, 0.07)) is None


def test_the_sagitta_is_how_far_the_centre_circle_bows_over_the_points_arc() -> None:
    """Points over arc angles 0 … 0.6 rad: the 1st-99th percentile arc is 0.588 rad, so the
    sagitta is c·(1 − cos 0.294) = 7.6 mm for c = 177 mm; a straight patch's is ~0."""
    rng = np.random.default_rng(12)
    pts = _bend_points(rng, 0.177, 0.059, 5e-5, 2000)
    fit = fit_torus(pts, np.full(len(pts), 5e-5), axis=(np.zeros(3), np.array([1.0, 0.0, 0.0]), 0.06))
    assert fit is not None
    assert abs(fit.sagitta_m - 0.177 * (1.0 - np.cos(0.5 * 0.98 * 0.6))) < 2e-4
