"""Keyframe aggregation: closing by travel, rotation and time; points in the base frame at t_ns."""

from __future__ import annotations

import numpy as np

from pipeslam.frontend.keyframes import KeyframeAggregator
from pipeslam.geometry import invert, make_transform, matrix_from_rpy, transform_points


def _pose(x=0.0, yaw=0.0):
    return make_transform(matrix_from_rpy([0.0, 0.0, yaw]), [x, 0.0, 0.0])


def _feed(agg, poses, dt_ns=100_000_000, points=None):
    closed = []
    for k, T in enumerate(poses):
        pts = np.array([[1.0 + k, 0.5, 0.0]]) if points is None else points
        if agg.add(k * dt_ns, transform_points(T, pts), np.ones(len(pts)), T, T):
            closed.append((k, agg.close()))
    return closed


def test_closes_by_travel_counted_from_the_previous_keyframe():
    agg = KeyframeAggregator(distance_m=0.1, rotation_deg=90.0, time_s=100.0)
    closed = _feed(agg, [_pose(x=0.03 * k) for k in range(12)])
    # 3 cm steps: 0.12 m reached at frame 4, then 0.12 m after frame 4 at frame 8, 12 is not reached
    assert [k for k, _ in closed] == [4, 8]
    assert [kf.n_frames for _, kf in closed] == [5, 4]
    assert len(agg) == 3


def test_closes_by_rotation_and_by_time():
    agg = KeyframeAggregator(distance_m=10.0, rotation_deg=5.0, time_s=100.0)
    assert [k for k, _ in _feed(agg, [_pose(yaw=np.radians(2.0 * k)) for k in range(6)])] == [3]
    agg = KeyframeAggregator(distance_m=10.0, rotation_deg=90.0, time_s=0.5)
    assert [k for k, _ in _feed(agg, [_pose() for _ in range(12)])] == [5, 10]


def test_points_are_in_the_base_frame_at_the_newest_frame():
    agg = KeyframeAggregator(distance_m=0.15, rotation_deg=90.0, time_s=100.0)
    world = np.array([[2.0, 0.3, -0.1], [3.0, -0.2, 0.2]])
    poses = [_pose(x=0.1 * k, yaw=0.01 * k) for k in range(3)]
    for k, T in enumerate(poses):
        T_odom_lidar = T @ make_transform(np.eye(3), [0.1, 0.0, 0.0])
        done = agg.add(k * 10, world, np.full(2, 2.0), T_odom_lidar, T)
    assert done
    kf = agg.close()
    assert kf.t_ns == 20 and kf.n_frames == 3
    expected = transform_points(invert(poses[-1]), np.vstack([world] * 3))
    np.testing.assert_allclose(kf.points_base, expected, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(kf.ray_base, axis=1), 1.0)
    # the first frame's rays start at that frame's LiDAR origin
    origin0 = transform_points(
        invert(poses[-1]), (poses[0] @ make_transform(np.eye(3), [0.1, 0, 0]))[None, :3, 3]
    )
    ray0 = expected[0] - origin0[0]
    np.testing.assert_allclose(kf.ray_base[0], ray0 / np.linalg.norm(ray0))
    assert agg.close() is None
