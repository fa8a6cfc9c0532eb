"""The LiDAR front-end stage on a simulated drive through a jointed straight pipe."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from test_lidar_synth import T_BASE_LIDAR, cylinder_residual, pose_fn, simulate_scans, straight_pipe

from pipeslam.config import load_config
from pipeslam.frontend.lidar import LidarFrontend, run_lidar_frontend
from pipeslam.frontend.local_fit import PointLabel
from pipeslam.geometry import invert, make_transform, rpy_from_matrix, transform_points

RADIUS = 0.3
SPEED = 0.1  # m/s at 10 Hz: 1 cm per frame


def _config(extra=()):
    xyz = T_BASE_LIDAR[:3, 3].tolist()
    rpy = np.degrees(rpy_from_matrix(T_BASE_LIDAR[:3, :3])).tolist()
    return load_config(
        overrides=[
            f"lidar.extrinsic.xyz={xyz}",
            f"lidar.extrinsic.rpy_deg={rpy}",
            "lidar.min_range_m=0.3",
            "frontend.lidar.keyframe_distance_m=0.1",
            *extra,
        ]
    )


@pytest.fixture(scope="module")
def drive():
    world = straight_pipe(radius=RADIUS, joints=(1.0, 2.0, 3.0), gap_depth=0.03, gap_width=0.05)
    truth = pose_fn(speed=SPEED, yaw_rate=0.05, lateral_amp=0.01, lateral_hz=0.3)
    scans = simulate_scans(world, truth, 33, points_per_frame=2500, range_sigma=0.002, seed=5)

    def predicted(t_ns):  # dead reckoning that over-counts travel by 3 %
        T = truth(t_ns).copy()
        T[:, 0, 3] *= 1.03
        return T

    return truth, predicted, scans


def test_keyframes_close_by_travel_and_lie_on_the_wall(drive):
    truth, _, scans = drive
    keyframes = run_lidar_frontend(scans, truth, _config())
    # 1 cm per frame, 10 cm per keyframe: frames 0..10 close the first (travel counted from frame 0)
    assert [kf.n_frames for kf in keyframes[:3]] == [11, 10, 10]
    for kf in keyframes:
        pts_world = transform_points(truth(np.array([kf.t_ns]))[0], kf.points_base[kf.wall_mask])
        res = cylinder_residual(pts_world, RADIUS)
        assert np.sqrt(np.mean(res**2)) < 0.002
        assert kf.fit is not None and kf.fit.shape == "straight"
        assert abs(kf.fit.radius_m - RADIUS) < 0.003
        assert kf.point_sigma_m.shape == (len(kf.points_base),)
        assert np.all((kf.point_sigma_m > 0) & (kf.point_sigma_m <= 0.02 + 1e-12))


def test_registration_corrects_what_it_sees_and_admits_what_it_does_not(drive):
    truth, predicted, scans = drive
    frontend = LidarFrontend(_config())
    keyframes = [kf for s in scans if (kf := frontend.add_scan(s, predicted)) is not None]
    assert keyframes[0].registration is None
    for prev, kf in itertools.pairwise(keyframes):
        reg = kf.registration
        assert reg is not None and reg.converged
        T_true = invert(truth(np.array([prev.t_ns]))[0]) @ truth(np.array([kf.t_ns]))[0]
        err = invert(T_true) @ reg.T_target_source
        assert np.linalg.norm(err[1:3, 3]) < 0.002  # across the axis: well seen
        # the joints let ICP see along the axis too: the 3 mm over-count shrinks
        assert abs(err[0, 3]) < 0.6 * 0.03 * 0.1
        weak_axis = reg.eigenvectors[:, 0]
        assert abs(weak_axis[0]) > 0.9  # the weakest direction is roll about the axis


def test_debris_and_low_confidence_points_do_not_reach_registration():
    world = straight_pipe(radius=RADIUS)
    from test_lidar_synth import sphere_obstacle

    world.obstacles.append(sphere_obstacle([1.2, 0.0, -RADIUS], 0.12))
    truth = pose_fn(speed=SPEED)
    scans = simulate_scans(world, truth, 11, points_per_frame=2500, range_sigma=0.002, seed=9)
    noisy = []
    rng = np.random.default_rng(1)
    for s in scans:  # add low-confidence (tag 3) ghost points in mid-air
        ghost = rng.uniform([0.5, -0.1, -0.1], [2.0, 0.1, 0.1], (200, 3))
        noisy.append(
            type(s)(
                t_ns=s.t_ns,
                points=np.vstack([s.points, ghost]),
                point_offset_ns=np.concatenate([s.point_offset_ns, np.zeros(200, np.int64)]),
                tag=np.concatenate([s.tag, np.full(200, 3, np.uint8)]),
            )
        )
    (kf,) = run_lidar_frontend(noisy, truth, _config())
    pts_world = transform_points(truth(np.array([kf.t_ns]))[0], kf.points_base)
    assert not np.any(np.hypot(pts_world[:, 1], pts_world[:, 2]) < 0.12)  # no ghost survived
    debris = kf.labels == PointLabel.DEBRIS
    assert debris.sum() > 30
    assert not np.any(kf.registration_mask & debris)
    assert np.all(np.linalg.norm(pts_world[debris] - [1.2, 0, -RADIUS], axis=1) < 0.12 + 0.01)


def test_flush_returns_the_partial_keyframe(drive):
    truth, _, scans = drive
    frontend = LidarFrontend(_config())
    for s in scans[:4]:
        assert frontend.add_scan(s, truth) is None
    kf = frontend.flush(truth)
    assert kf is not None and kf.n_frames == 4
    assert frontend.flush(truth) is None
    np.testing.assert_allclose(kf.T_odom_base, truth(np.array([scans[3].t_ns]))[0])
    assert make_transform(np.eye(3), np.zeros(3)).shape == (4, 4)
