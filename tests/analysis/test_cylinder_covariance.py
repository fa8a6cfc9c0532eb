"""The robust fit's covariance is honest under range-dependent LiDAR noise.

A forward-looking sensor (70° cone, off the pipe axis) sees the wall of a
pipe; each return is displaced along its ray by Gaussian range noise whose σ
grows with range.  The radial σ of a point is the range σ times the cosine
between the ray and the wall normal.  Over seeded draws, the spread of the
fitted radius and axis position must match the σ the fit predicts.
"""

from __future__ import annotations

import numpy as np
import pytest

from pipeslam.cylinder import fit_cylinder

RADIUS = 0.225
SENSOR = np.array([0.0, 0.03, -0.02])
AXIS = np.array([1.0, 0.0, 0.0])
X_REF = 2.0


def lidar_wall_points(rng, n=1500, half_cone_deg=35.0, max_range=6.0):
    """Returns (points, radial sigmas) of one scan of the wall of a pipe along x."""
    ct = rng.uniform(np.cos(np.radians(half_cone_deg)), 1.0, 4 * n)
    az = rng.uniform(0, 2 * np.pi, 4 * n)
    st = np.sqrt(1 - ct**2)
    rays = np.column_stack([ct, st * np.cos(az), st * np.sin(az)])
    # intersect s ↦ SENSOR + s·ray with y² + z² = R²
    a = np.sum(rays[:, 1:] ** 2, axis=1)
    b = 2 * rays[:, 1:] @ SENSOR[1:]
    c = SENSOR[1:] @ SENSOR[1:] - RADIUS**2
    s = (-b + np.sqrt(b**2 - 4 * a * c)) / (2 * a)
    keep = s < max_range
    rays, s = rays[keep][:n], s[keep][:n]
    truth = SENSOR + s[:, None] * rays
    sigma_range = 0.002 + 0.004 * s  # m: grows with range
    normal = np.column_stack([np.zeros(len(s)), truth[:, 1:] / RADIUS])
    sigma_radial = sigma_range * np.abs(np.sum(rays * normal, axis=1))
    noisy = truth + (sigma_range * rng.standard_normal(len(s)))[:, None] * rays
    return noisy, sigma_radial


def axis_yz_at(fit, x):
    return fit.point[1:] + (x - fit.point[0]) / fit.direction[0] * fit.direction[1:]


def test_predicted_sigmas_match_the_spread_over_noise_draws():
    rng = np.random.default_rng(2024)
    radii, offsets, var_r, var_offset = [], [], [], []
    for _ in range(50):
        pts, sig = lidar_wall_points(rng)
        fit = fit_cylinder(pts, sigmas=sig, init=(SENSOR, AXIS, 0.2))
        radii.append(fit.radius_m)
        offsets.append(axis_yz_at(fit, X_REF))
        # predicted covariance of the axis crossing x = X_REF: move the point along the axis
        E = fit.T_world_fit[1:3, 1:3]  # world y, z of the frame's e1, e2
        lever = (X_REF - fit.point[0]) / fit.direction[0]
        Jp = np.hstack([E, lever * E])  # d(y, z)/d(Y0, Z0, φ, θ) at small angles
        C = fit.covariance[np.ix_([0, 1, 3, 4], [0, 1, 3, 4])]
        var_offset.append(np.trace(Jp @ C @ Jp.T))
        var_r.append(fit.radius_sigma_m**2)
    radii, offsets = np.asarray(radii), np.asarray(offsets)
    spread_r = np.std(radii, ddof=1)
    spread_offset = np.sqrt(np.sum(np.var(offsets, axis=0, ddof=1)))
    assert spread_r == pytest.approx(np.sqrt(np.mean(var_r)), rel=0.2)
    assert spread_offset == pytest.approx(np.sqrt(np.mean(var_offset)), rel=0.2)
    # and the estimate is unbiased
    assert abs(radii.mean() - RADIUS) < 3 * spread_r / np.sqrt(len(radii))
