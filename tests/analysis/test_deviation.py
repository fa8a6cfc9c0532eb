"""Centreline, wall coordinates, Fourier sections and deviations against closed-form truth."""

from __future__ import annotations

import numpy as np
import pytest

from pipeslam.analysis import analyze
from pipeslam.analysis.centerline import build_centerline, project_points
from pipeslam.analysis.harmonics import fit_harmonics, group_median
from pipeslam.analysis.synthetic import SyntheticDefect, make_pipe_cloud
from pipeslam.config import PipeslamConfig
from pipeslam.errors import EstimationError, InputError


@pytest.mark.parametrize("n_used", [7, 300])  # few large groups (selection), many small (one sort)
def test_group_median_matches_numpy(n_used):
    rng = np.random.default_rng(1)
    groups = rng.integers(0, n_used, 500)
    values = np.round(rng.normal(size=500), 1)  # ties
    med = group_median(values, groups, n_used + 2)
    for g in range(n_used):
        inside = values[groups == g]
        assert med[g] == np.median(inside) if inside.size else np.isnan(med[g])
    assert np.isnan(med[n_used]) and np.isnan(med[n_used + 1])
    order = np.argsort(groups, kind="stable")  # already grouped: the same medians, unreordered
    grouped = group_median(values[order], groups[order], n_used + 2, grouped=True)
    np.testing.assert_array_equal(grouped, med)


def test_harmonics_recover_exact_coefficients_and_reject_outliers():
    rng = np.random.default_rng(2)
    n = 4000
    slice_index = rng.integers(0, 3, n)
    theta = rng.uniform(0, 2 * np.pi, n)
    truth = np.array(
        [
            [0.2, 0.01, -0.02, 0.003, 0.001],
            [0.3, 0.0, 0.0, 0.0, -0.004],
            [0.1, -0.005, 0.0, 0.0, 0.0],
        ]
    )
    A = np.stack(
        [np.ones(n), np.cos(theta), np.sin(theta), np.cos(2 * theta), np.sin(2 * theta)], 1
    )
    rho = np.einsum("ij,ij->i", A, truth[slice_index]) + rng.normal(0, 1e-4, n)
    rho[::50] += 0.3  # 2 % gross outliers
    fit = fit_harmonics(slice_index, 4, theta, rho, order=2)
    np.testing.assert_allclose(fit.coeffs[:3], truth, atol=2e-5)
    assert np.all(np.isnan(fit.coeffs[3]))  # an empty slice
    assert np.all(fit.weights[::50] == 0.0)
    sigma_a0 = np.sqrt(fit.cov[:3, 0, 0])
    assert np.all((sigma_a0 > 1e-6) & (sigma_a0 < 1e-5))  # ≈ 1e-4 / sqrt(n/3)


def test_centerline_follows_a_bend_and_sets_chainage_from_the_first_pose():
    pipe = make_pipe_cloud(
        length_m=6.0,
        radius_m=0.15,
        bend_start_m=2.0,
        bend_angle_deg=60.0,
        bend_radius_m=1.2,
        density_per_cm2=1.5,
        seed=4,
    )
    cl = build_centerline(pipe.positions_map, pipe.points_map)
    wc = project_points(cl, pipe.points_map)
    # radial distances from the traced axis are the true radius up to the noise (3 mm)
    inner = (wc.chainage_m > 0.3) & (wc.chainage_m < 5.7)
    assert np.median(wc.rho_m[inner]) == pytest.approx(0.15, abs=3e-4)
    assert 1.4826 * np.median(np.abs(wc.rho_m[inner] - 0.15)) == pytest.approx(0.003, rel=0.2)
    # chainage: arc length from the first pose (at chainage 0 of the truth)
    assert project_points(cl, pipe.positions_map[:1]).chainage_m[0] == pytest.approx(0.0, abs=1e-9)
    end = np.array(
        [
            [
                2.0 + 1.2 * np.sin(np.pi / 3) + 2.0 * np.cos(np.pi / 3),
                1.2 * (1 - np.cos(np.pi / 3)) + 2.0 * np.sin(np.pi / 3),
                0.0,
            ]
        ]
    )
    arc = 2.0 + 1.2 * np.pi / 3 + 2.0
    assert project_points(cl, end).chainage_m[0] == pytest.approx(arc, abs=0.02)


def test_clock_convention_top_is_zero_right_is_ninety():
    pipe = make_pipe_cloud(length_m=3.0, radius_m=0.2, density_per_cm2=0.5, seed=6)
    cl = build_centerline(pipe.positions_map, pipe.points_map)
    probes = np.array(
        [[1.5, 0.0, 0.2], [1.5, -0.2, 0.0], [1.5, 0.0, -0.2], [1.5, 0.2, 0.0]]
    )  # top, right, bottom, left
    clock = project_points(cl, probes).clock_deg
    np.testing.assert_allclose((clock + 1.0) % 360.0 - 1.0, [0.0, 90.0, 180.0, 270.0], atol=1.0)


def test_deviation_is_zero_mean_on_the_wall_and_positive_into_a_dent():
    pipe = make_pipe_cloud(
        length_m=4.0,
        radius_m=0.15,
        density_per_cm2=1.5,
        noise_m=0.002,
        seed=12,
        defects=[SyntheticDefect("dent", 2.0, 150.0, 0.01, 0.3, 60.0)],
    )
    analysis = analyze(pipe.to_products(), PipeslamConfig())
    wc, dev = analysis.coords, analysis.deviation_m
    clock_off = (wc.clock_deg - 150.0 + 180.0) % 360.0 - 180.0
    in_dent = (np.abs(wc.chainage_m - 2.0) < 0.03) & (np.abs(clock_off) < 5.0)
    far = np.abs(wc.chainage_m - 2.0) > 0.5
    assert np.median(dev[in_dent]) == pytest.approx(0.01, abs=0.0015)
    assert abs(np.median(dev[far])) < 2e-4
    assert 1.4826 * np.median(np.abs(dev[far])) == pytest.approx(0.002, rel=0.2)
    assert analysis.anomalous[in_dent].all() and analysis.anomalous[far].mean() < 0.01


def test_bad_inputs_raise_with_the_shape_named():
    with pytest.raises(InputError, match=r"points_map must have shape \(N>=60, 3\), got \(10, 3\)"):
        build_centerline(np.zeros((3, 3)), np.zeros((10, 3)))
    rng = np.random.default_rng(0)
    scattered = rng.uniform(-50, 50, (100, 3))
    with pytest.raises(EstimationError, match=r"slices of 0\.1 m hold 30 map points"):
        build_centerline(np.array([[0.0, 0, 0], [1.0, 0, 0]]), scattered)
