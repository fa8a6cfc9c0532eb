"""The LiDAR baselines on a synthetic mission through a straight pipe (truth known)."""

from __future__ import annotations

import numpy as np
import pytest
from test_lidar_frontend import _config
from test_lidar_synth import cylinder_residual, pose_fn, simulate_scans, straight_pipe

from pipeslam.baselines import level_first_pose, run_kiss_icp, run_two_step
from pipeslam.errors import InputError
from pipeslam.geometry import invert, make_transform, matrix_from_rpy

RADIUS = 0.3
SPEED = 0.1


@pytest.fixture(scope="module")
def mission():
    world = straight_pipe(radius=RADIUS, joints=(1.0, 2.0), gap_depth=0.03, gap_width=0.05)
    truth = pose_fn(speed=SPEED, yaw_rate=0.03, lateral_amp=0.01, lateral_hz=0.3)
    scans = simulate_scans(world, truth, 15, points_per_frame=2500, range_sigma=0.002, seed=11)
    return truth, scans


def _check_products(products, truth, scans, method, lateral_m):
    traj = products.trajectory
    assert products.method == method and products.sensor == "lidar"
    np.testing.assert_array_equal(traj.t_ns, [s.t_ns for s in scans])
    R = traj.T_map_base[:, :3, :3]
    np.testing.assert_allclose(
        R @ np.swapaxes(R, 1, 2), np.broadcast_to(np.eye(3), R.shape), atol=1e-9
    )
    T_true = truth(traj.t_ns)  # the synthetic world starts level with yaw 0: map = world
    lateral = np.linalg.norm(traj.positions[:, 1:] - T_true[:, 1:3, 3], axis=1)
    assert lateral.max() < lateral_m
    # the map lies on the true wall (extrinsic and chaining right, joint grooves aside; one
    # merged voxel grid over all poses, so a drifting pose smears it a little)
    res = np.abs(cylinder_residual(products.points_map, RADIUS))
    assert np.median(res) < 0.004
    assert products.point_pose_index.shape == (len(products.points_map),)
    assert products.point_pose_index.max() == len(traj) - 1


def test_kiss_icp_runs_and_maps_the_wall(mission):
    truth, scans = mission
    products = run_kiss_icp(scans, _config(), T_map_base0=truth(np.array([scans[0].t_ns]))[0])
    _check_products(products, truth, scans, "kiss_icp", lateral_m=0.03)  # 5 cm voxels
    assert "voxel 0.050 m" in products.notes[0]  # R/6 from the first scan: 0.3 / 6


def test_two_step_runs_and_follows_the_encoder_where_icp_is_blind(mission):
    truth, scans = mission
    products = run_two_step(scans, truth, _config())
    _check_products(products, truth, scans, "two_step", lateral_m=0.01)
    np.testing.assert_allclose(
        products.trajectory.T_map_base[0], level_first_pose(truth(np.array([0]))[0])
    )


def test_level_first_pose_keeps_roll_and_pitch_only():
    T = make_transform(matrix_from_rpy([0.1, -0.2, 1.3]), [5.0, 6.0, 7.0])
    L = level_first_pose(T)
    np.testing.assert_allclose(L[:3, 3], 0.0)
    np.testing.assert_allclose(L[:3, :3], matrix_from_rpy([0.1, -0.2, 0.0]), atol=1e-12)
    assert invert(L).shape == (4, 4)


def test_baselines_name_their_input_errors(mission):
    truth, scans = mission
    with pytest.raises(InputError, match="second pass must be lower"):
        run_two_step(scans, truth, _config(), thresholds_m=(0.02, 0.05))
    with pytest.raises(InputError, match="1 usable lidar scans, need at least 2"):
        run_two_step(scans[:1], truth, _config())
    with pytest.raises(InputError, match="no LiDAR scan or ring frame with points"):
        run_kiss_icp([], _config())
