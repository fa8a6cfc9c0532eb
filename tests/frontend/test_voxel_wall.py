"""Voxel centroids on a curved wall: count weights and the move to the points' mean radius."""

import numpy as np
import pytest

from pipeslam.config import load_config
from pipeslam.cylinder import fit_cylinder
from pipeslam.errors import InputError
from pipeslam.frontend.lidar import LidarFrontend
from pipeslam.frontend.lidar_preprocess import voxel_reduce
from pipeslam.frontend.voxel_wall import centroid_sigma, centroids_at_mean_radius
from pipeslam.sim import load_scenario, simulate_mission
from pipeslam.types import LidarScan, Role

R = 0.15


def _wall(n: int, sigma: float, seed: int) -> np.ndarray:
    """Points on a 1 m stretch of a cylinder of radius R along x, radial noise sigma."""
    rng = np.random.default_rng(seed)
    phi = rng.uniform(0.0, 2 * np.pi, n)
    r = R + sigma * rng.standard_normal(n)
    return np.column_stack([rng.uniform(0.0, 1.0, n), r * np.cos(phi), r * np.sin(phi)])


def test_moved_centroids_carry_their_points_mean_radius_exactly():
    points = _wall(200_000, 0.002, seed=1)
    grid = voxel_reduce(points, 0.01, seed=2)
    moved = centroids_at_mean_radius(grid.centroids, grid.inverse, points, np.zeros(3), np.array([1.0, 0, 0]))
    rho_points = np.hypot(points[:, 1], points[:, 2])
    rho_moved = np.hypot(moved[:, 1], moved[:, 2])
    rho_centroids = np.hypot(grid.centroids[:, 1], grid.centroids[:, 2])
    # Σ_v n_v ρ(c'_v) = Σ_i ρ_i, and the axial coordinate is untouched
    assert np.sum(grid.counts * rho_moved) == pytest.approx(np.sum(rho_points), rel=1e-12)
    np.testing.assert_allclose(moved[:, 0], grid.centroids[:, 0], atol=1e-15)
    # the centroids themselves lie inside the wall by about ℓ²/(24R) (here 10-30 µm)
    deficit = np.average(rho_moved - rho_centroids, weights=grid.counts)
    assert 5e-6 < deficit < 60e-6


def test_count_weighted_moved_centroids_fit_the_radius_that_one_per_voxel_overstates():
    points = _wall(300_000, 0.003, seed=3)
    grid = voxel_reduce(points, 0.01, seed=4)
    sigma_one = np.full(len(grid.counts), 0.003)
    plain = fit_cylinder(grid.centroids, sigmas=sigma_one)
    moved = centroids_at_mean_radius(grid.centroids, grid.inverse, points, plain.point, plain.direction)
    fixed = fit_cylinder(moved, sigmas=centroid_sigma(sigma_one, grid.counts))
    raw = fit_cylinder(points)
    assert plain.radius_m - R > 10e-6  # each voxel counted once: long
    assert abs(fixed.radius_m - raw.radius_m) < 2e-6
    assert abs(fixed.radius_m - R) < 3 * raw.radius_sigma_m + 1e-6


def test_centroid_sigma_divides_by_root_count_and_checks_shapes():
    np.testing.assert_allclose(centroid_sigma(np.array([0.004, 0.004]), np.array([1, 4])), [0.004, 0.002])
    with pytest.raises(InputError, match=r"centroid_sigma: point_sigma_m \(2,\) and counts \(3,\) differ"):
        centroid_sigma(np.ones(2), np.ones(3, dtype=np.int64))
    with pytest.raises(InputError, match="centroids_at_mean_radius: expected"):
        centroids_at_mean_radius(np.zeros((2, 3)), np.zeros(3, dtype=np.int64), np.zeros((4, 3)), np.zeros(3), np.ones(3))


def test_keyframe_wall_fits_the_true_radius_on_a_simulated_clean_pipe():
    """Clean 300 mm pipe, true poses: the keyframes' wall fits (their own σ) read the true radius.

    With one unweighted centroid per 1 cm voxel they read long: +10.3 µm on average here
    at commit 7ecd322 (+18 µm over 1 m, seed 71), +20.2 µm with the scan thinning of
    471eaff (``scan_max_points``); with count weights and the move −5.4 µm and +3.2 µm
    (keyframe scatter 3 and 13 µm: the mean of 8 is ±1.1 and ±4.7 µm).
    """
    sc = load_scenario("clean", ["robot.travel_m=0.5", "robot.stops=[]"])
    sim = simulate_mission(sc, seed=73)
    radius = sc.pipe.diameter_m / 2
    config = load_config(base=sim.mission_config)
    lo, hi = config.estimator.axis_window_m
    frontend = LidarFrontend(config)
    errors = []
    for m in sim.messages():
        if m.role != Role.LIDAR or not isinstance(m.record, LidarScan):
            continue
        kf = frontend.add_scan(m.record, sim.truth_pose)
        if kf is None:
            continue
        wall = kf.points_base[kf.wall_mask]
        window = (wall[:, 0] >= lo) & (wall[:, 0] <= hi)
        fit = fit_cylinder(wall[window], sigmas=kf.point_sigma_m[kf.wall_mask][window])
        errors.append(fit.radius_m - radius)
    assert len(errors) >= 4
    assert -10e-6 < np.mean(errors) < 5e-6, f"keyframe radius errors {np.round(np.array(errors) * 1e6, 1)} um"
