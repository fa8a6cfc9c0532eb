"""Local pipe fit per keyframe: classification and wall labelling on synthetic clouds."""

from __future__ import annotations

import numpy as np
import pytest
from test_lidar_synth import (
    T_BASE_LIDAR,
    bend_pipe,
    capped_cylinder,
    open_end_pipe,
    pose_fn,
    simulate_scans,
    sphere_obstacle,
    straight_pipe,
)

from pipeslam.config import LidarFrontendConfig
from pipeslam.frontend.lidar_preprocess import range_mask, voxel_downsample
from pipeslam.frontend.local_fit import PointLabel, fit_local_pipe, predicted_radial_sigma
from pipeslam.geometry import transform_points

CFG = LidarFrontendConfig()
RADIUS = 0.3


def _cloud(world, seed=0, max_range=8.0):
    poses = pose_fn(speed=0.0)
    scans = simulate_scans(world, poses, 5, seed=seed, t0_ns=seed * 10**9, range_sigma=0.003)
    pts = np.vstack([s.points for s in scans])
    return voxel_downsample(
        transform_points(T_BASE_LIDAR, pts[range_mask(pts, 0.3, max_range)]), 0.01
    )


def _truth_axis_in_base():
    T_base_world = np.linalg.inv(pose_fn(speed=0.0)(np.array([0]))[0])
    return T_base_world[:3, :3] @ np.array([1.0, 0, 0]), transform_points(
        T_base_world, np.zeros((1, 3))
    )[0]


def _junction():
    world = straight_pipe(radius=RADIUS)
    world.pieces.append(capped_cylinder([1.6, 0, 0], [0, 1, 0], 0.2, 3.0))
    return world


@pytest.mark.parametrize(
    ("world", "shape"),
    [
        (straight_pipe(radius=RADIUS), "straight"),
        (bend_pipe(radius=RADIUS, straight_m=1.2, angle_deg=90.0), "bend"),
        (bend_pipe(radius=RADIUS, straight_m=1.2, angle_deg=45.0), "bend"),
        (open_end_pipe(radius=RADIUS, end_x=1.8, wall_x=3.0), "end"),
        (_junction(), "junction"),
    ],
    ids=["straight", "bend90", "bend45", "open_end", "junction"],
)
def test_shape_and_radius(world, shape):
    fit, labels = fit_local_pipe(_cloud(world), None, CFG)
    assert fit is not None
    assert fit.shape == shape
    assert abs(fit.radius_m - RADIUS) < 0.002
    axis, _ = _truth_axis_in_base()
    assert abs(fit.direction_base @ axis) > np.cos(np.radians(0.5))
    assert labels.shape == (len(_cloud(world)),)


def test_straight_fit_covariance_is_consistent_with_its_error():
    fit, labels = fit_local_pipe(_cloud(straight_pipe(radius=RADIUS)), None, CFG)
    assert np.all(labels == PointLabel.WALL)
    sigma_r = np.sqrt(fit.covariance[4, 4])
    assert 0 < sigma_r < 1e-3
    assert (
        abs(fit.radius_m - RADIUS) < 5 * sigma_r + 2e-4
    )  # bias from voxel centroids on a curved wall
    np.testing.assert_allclose(fit.covariance, fit.covariance.T, rtol=1e-9, atol=1e-18)


def test_open_end_points_are_beyond_the_end():
    pts = _cloud(open_end_pipe(radius=RADIUS, end_x=1.8, wall_x=3.0))
    _, labels = fit_local_pipe(pts, None, CFG)
    world_x = transform_points(pose_fn(speed=0.0)(np.array([0]))[0], pts)[:, 0]
    on_back_wall = world_x > 2.95
    assert on_back_wall.sum() > 500
    assert np.mean(labels[on_back_wall] == PointLabel.BEYOND_END) > 0.98
    assert np.mean(labels[world_x < 1.5] == PointLabel.WALL) > 0.99


def test_debris_is_labelled_and_kept_out_of_the_wall():
    centre, r = np.array([1.5, 0.0, -RADIUS]), 0.12
    world = straight_pipe(radius=RADIUS)
    world.obstacles.append(sphere_obstacle(centre, r))
    pts = _cloud(world)
    fit, labels = fit_local_pipe(pts, None, CFG)
    pts_w = transform_points(pose_fn(speed=0.0)(np.array([0]))[0], pts)
    on_sphere = np.abs(np.linalg.norm(pts_w - centre, axis=1) - r) < 0.01
    clearly_inside = on_sphere & (np.hypot(pts_w[:, 1], pts_w[:, 2]) < RADIUS - 0.02)
    assert clearly_inside.sum() > 50
    assert np.mean(labels[clearly_inside] == PointLabel.DEBRIS) > 0.95
    assert np.all(on_sphere[labels == PointLabel.DEBRIS])
    assert fit.shape == "straight"


def test_open_end_into_nothing_needs_the_range_gate_to_be_seen():
    pts = _cloud(open_end_pipe(radius=RADIUS, end_x=1.8, wall_x=100.0, half_width=100.0))
    sensor = T_BASE_LIDAR[:3, 3]
    fit, _ = fit_local_pipe(pts, None, CFG, sensor_base=sensor, max_range_m=8.0)
    assert fit is not None and fit.shape == "end"
    # a wall that stops at the range gate is not an end
    for max_range in (2.0, 8.0):
        pts = _cloud(straight_pipe(radius=RADIUS), max_range=max_range)
        fit, _ = fit_local_pipe(pts, None, CFG, sensor_base=sensor, max_range_m=max_range)
        assert fit is not None and fit.shape == "straight"


def test_too_few_points_give_no_fit_and_reject_nothing():
    fit, labels = fit_local_pipe(np.zeros((10, 3)), None, CFG)
    assert fit is None
    assert np.all(labels == PointLabel.WALL)


def test_predicted_sigma_closed_form():
    ray = np.array([[1.0, 0, 0], [np.cos(0.3), np.sin(0.3), 0]])
    normal = np.array([[1.0, 0, 0], [1.0, 0, 0]])
    sigma = predicted_radial_sigma(np.array([2.0, 4.0]), ray, normal, 0.02, 0.005)
    assert sigma[0] == pytest.approx(0.02)
    expected = np.hypot(0.02 * np.cos(0.3), 0.5 * 4.0 * 0.005 * np.sin(0.3))
    assert sigma[1] == pytest.approx(expected)
