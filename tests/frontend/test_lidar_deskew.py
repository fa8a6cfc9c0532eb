"""Deskew: a frame taken while the robot sways and turns is straighter after motion compensation."""

from __future__ import annotations

import numpy as np
import pytest
from test_lidar_synth import T_BASE_LIDAR, cylinder_residual, pose_fn, simulate_scans, straight_pipe

from pipeslam.cylinder import fit_cylinder
from pipeslam.errors import InputError
from pipeslam.frontend.deskew import deskew_to_base, deskew_to_odom
from pipeslam.frontend.lidar_points import rotation_angles, rotation_vectors
from pipeslam.frontend.lidar_preprocess import range_mask
from pipeslam.geometry import so3_exp, so3_log, transform_points

RADIUS = 0.3


@pytest.fixture(scope="module")
def moving_frame():
    # 0.6 rad/s yaw with 3 cm lateral sway at 2 Hz: centimetres of motion inside one 100 ms frame
    poses = pose_fn(speed=0.05, yaw_rate=0.6, lateral_amp=0.03, lateral_hz=2.0)
    scan = simulate_scans(
        straight_pipe(radius=RADIUS),
        poses,
        1,
        t0_ns=50_000_000,
        points_per_frame=4000,
        range_sigma=0.001,
        seed=3,
    )[0]
    keep = range_mask(scan.points, 0.3, 8.0)
    return poses, scan.points[keep], scan.t_ns + scan.point_offset_ns[keep], scan.t_ns


def test_deskewed_points_lie_on_the_true_wall(moving_frame):
    poses, pts, t_pts, t_ref = moving_frame
    T_ref = poses(np.array([t_ref]))[0]
    skewed = transform_points(T_ref @ T_BASE_LIDAR, pts)  # every point at the frame time
    deskewed = transform_points(T_ref, deskew_to_base(pts, t_pts, poses, T_BASE_LIDAR, t_ref))
    rms_skewed = np.sqrt(np.mean(cylinder_residual(skewed, RADIUS) ** 2))
    rms_deskewed = np.sqrt(np.mean(cylinder_residual(deskewed, RADIUS) ** 2))
    assert rms_skewed > 0.005
    assert rms_deskewed < 0.0015  # the 1 mm range noise, plus interpolation error


def test_cylinder_fit_rmse_drops_after_deskew(moving_frame):
    poses, pts, t_pts, t_ref = moving_frame
    skewed_base = transform_points(T_BASE_LIDAR, pts)
    deskewed_base = deskew_to_base(pts, t_pts, poses, T_BASE_LIDAR, t_ref)
    fit_skewed = fit_cylinder(skewed_base, radius_range=(0.1, 1.0), robust=False)
    fit_deskewed = fit_cylinder(deskewed_base, radius_range=(0.1, 1.0), robust=False)
    assert fit_deskewed.rmse_m < 0.5 * fit_skewed.rmse_m
    assert abs(fit_deskewed.radius_m - RADIUS) < 0.002


def test_constant_pose_is_a_rigid_transform():
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(50, 3))
    T = pose_fn(speed=0.0, x0=1.5)(np.array([0]))[0]
    out = deskew_to_odom(
        pts,
        np.arange(50, dtype=np.int64) * 1000,
        lambda t: np.repeat(T[None], len(t), 0),
        T_BASE_LIDAR,
    )
    np.testing.assert_allclose(out, transform_points(T @ T_BASE_LIDAR, pts), atol=1e-12)


def test_bad_poses_at_is_named():
    pts = np.zeros((3, 3))
    with pytest.raises(InputError, match=r"poses_at: expected shape \(16, 4, 4\)"):
        deskew_to_odom(pts, np.array([0, 5, 10]), lambda t: np.eye(4), T_BASE_LIDAR)
    with pytest.raises(InputError, match=r"point_t_ns: expected shape \(3,\)"):
        deskew_to_odom(pts, np.array([0, 5]), lambda t: np.eye(4), T_BASE_LIDAR)


def test_rotation_vectors_and_angles_match_so3_log():
    rng = np.random.default_rng(4)
    axes = rng.normal(size=(200, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.concatenate([[0.0, 1e-12, 1e-8], np.geomspace(1e-6, 3.0, 197)])
    theta = axes * angles[:, None]
    R = so3_exp(theta)
    np.testing.assert_allclose(rotation_vectors(R), theta, atol=1e-12)
    np.testing.assert_allclose(rotation_angles(R), angles, atol=1e-12)
    np.testing.assert_allclose(rotation_vectors(R), so3_log(R), atol=1e-12)
