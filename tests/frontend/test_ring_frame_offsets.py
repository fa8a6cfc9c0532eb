"""A ring keyframe's radius with per-frame centres: free of the frames' sideways misplacement."""

import numpy as np
import pytest

from pipeslam.cylinder import fit_cylinder
from pipeslam.errors import EstimationError, InputError
from pipeslam.frontend.ring_frame_offsets import radius_with_frame_offsets, refit_radius_per_frame

R = 0.059


def _stack(offsets_m: np.ndarray, n: int = 360, noise_m: float = 0.0, seed: int = 0):
    """Rings (sections ⟂ x, radius R) 3 mm apart, each shifted sideways by its row of ``offsets_m`` (F, 2)."""
    rng = np.random.default_rng(seed)
    psi = 2 * np.pi * np.arange(n) / n
    rings = []
    for f, (dy, dz) in enumerate(offsets_m):
        r = R + noise_m * rng.standard_normal(n)
        rings.append(np.column_stack([np.full(n, 0.003 * f), dy + r * np.cos(psi), dz + r * np.sin(psi)]))
    frame = np.repeat(np.arange(len(offsets_m)), n)
    return np.concatenate(rings), frame


def test_a_sheared_stack_reads_short_by_r_beta_squared_over_4_and_the_refit_does_not():
    # centres wander 0.3 mm sideways over 10 frames (27 mm): the stack's axis tilts by β ≈ 0.6/27
    f = np.arange(10)
    offsets = np.column_stack([3e-4 * np.sin(2 * np.pi * f / 12), 2e-4 * np.cos(2 * np.pi * f / 9)])
    points, frame = _stack(offsets)
    sigma = np.full(len(points), 1e-5)
    stacked = fit_cylinder(points, sigmas=sigma)
    beta_sq = np.sum(np.polyfit(0.003 * f, offsets, 1)[0] ** 2)  # the centres' trend, rad²
    assert stacked.radius_m - R == pytest.approx(-R * beta_sq / 4, rel=0.3)
    assert stacked.radius_m - R < -2e-6
    rig_x = np.array([1.0, 0.0, 0.0])  # the rings' normal
    radius, _ = radius_with_frame_offsets(
        points, sigma, frame, stacked.point, stacked.direction, stacked.radius_m, rig_x
    )
    assert abs(radius - R) < 0.05e-6
    refit = refit_radius_per_frame(stacked, points, sigma, frame, rig_x)
    assert refit.radius_m == pytest.approx(radius, abs=1e-12)
    np.testing.assert_allclose(refit.direction, stacked.direction)


def test_the_refit_sigma_matches_its_scatter_over_seeds():
    f = np.arange(8)
    offsets = np.column_stack([3e-4 * np.sin(f), 3e-4 * np.cos(1.3 * f)])
    errors, sigmas = [], []
    for seed in range(30):
        points, frame = _stack(offsets, n=120, noise_m=7e-5, seed=seed)
        sigma = np.full(len(points), 7e-5)
        stacked = fit_cylinder(points, sigmas=sigma)
        r, s = radius_with_frame_offsets(
            points, sigma, frame, stacked.point, stacked.direction, stacked.radius_m, np.array([1.0, 0, 0])
        )
        errors.append(r - R)
        sigmas.append(s)
    z = np.array(errors) / np.array(sigmas)
    assert abs(np.mean(errors)) < 3 * np.mean(sigmas) / np.sqrt(30)
    assert 0.7 < np.sqrt(np.mean(z**2)) < 1.4


def test_bad_input_is_named():
    with pytest.raises(InputError, match="radius_with_frame_offsets: expected"):
        radius_with_frame_offsets(np.zeros((5, 3)), np.ones(4), np.zeros(5, dtype=int), np.zeros(3), np.ones(3), R)
    with pytest.raises(EstimationError, match="radius_with_frame_offsets: 6 points for 7 parameters"):
        radius_with_frame_offsets(np.ones((6, 3)), np.ones(6), np.array([0, 0, 1, 1, 0, 1]), np.zeros(3),
                                  np.array([1.0, 0, 0]), R)


def test_compact_jacobian_and_normal_equations_match_the_dense_numeric_ones():
    from pipeslam.frontend.ring_frame_offsets import _normal_equations, _residuals_jacobian

    rng = np.random.default_rng(4)
    n, n_frames = 300, 4
    f_idx = rng.integers(0, n_frames, n)
    ang = rng.uniform(0.0, 2.0 * np.pi, n)
    v = np.column_stack([rng.uniform(-0.05, 0.05, n), R * np.cos(ang), R * np.sin(ang)])
    x = np.concatenate([rng.normal(0, 1e-3, 2 * n_frames), [0.01, -0.02, R + 1e-3]])
    e, J = _residuals_jacobian(x, v, f_idx, n_frames)
    dense = np.zeros((n, len(x)))
    rows = np.arange(n)
    dense[rows, f_idx], dense[rows, n_frames + f_idx] = J[:, 0], J[:, 1]
    dense[:, -3:] = J[:, 2:]
    numeric = np.zeros_like(dense)
    for j in range(len(x)):
        dx = np.zeros(len(x))
        dx[j] = 1e-7
        numeric[:, j] = (_residuals_jacobian(x + dx, v, f_idx, n_frames)[0]
                         - _residuals_jacobian(x - dx, v, f_idx, n_frames)[0]) / 2e-7
    np.testing.assert_allclose(dense, numeric, atol=1e-6)
    w = rng.uniform(0.5, 2.0, n)
    A, g = _normal_equations(J, e, w, f_idx, n_frames)
    np.testing.assert_allclose(A, dense.T @ (w[:, None] * dense), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(g, dense.T @ (w * e), rtol=1e-12, atol=1e-15)
