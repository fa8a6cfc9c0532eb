"""Real recordings by others, read in place: decoded values against independent quantities."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader

from pipeslam.io import open_mission
from pipeslam.types import EncoderSample, ImuSample, Role


def test_jackal_odometry_distance_matches_integrated_speed(shared_data: Path) -> None:
    bag = shared_data / "robot_localization" / "test2.bag"
    with open_mission(bag) as mission:
        enc = [m.record for m in mission.messages({Role.ENCODER})]
    assert all(isinstance(r, EncoderSample) for r in enc)
    # independent: ∫|twist.linear.x| dt straight from rosbags
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.msgtype == "nav_msgs/msg/Odometry"]
        speeds, stamps = [], []
        for conn, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            speeds.append(msg.twist.twist.linear.x)
            stamps.append(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
    integrated = float(np.sum(np.abs(speeds[1:]) * np.diff(stamps)))
    assert enc[0].distance_m == 0.0  # type: ignore[union-attr]
    assert abs(enc[-1].distance_m - integrated) < 1e-3 * integrated  # type: ignore[union-attr]


def test_jackal_imu_is_gravity_and_unit_quaternions(shared_data: Path) -> None:
    with open_mission(shared_data / "robot_localization" / "test2.bag") as mission:
        imu = [m.record for m in mission.messages({Role.IMU})]
    assert len(imu) == 3061 and all(isinstance(r, ImuSample) for r in imu)
    q = np.array([r.orientation_xyzw for r in imu])  # type: ignore[union-attr]
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-3)
    acc = np.array([r.linear_acceleration for r in imu])  # type: ignore[union-attr]
    assert abs(np.linalg.norm(acc, axis=1).mean() - 9.81) < 0.2  # a ground robot: mostly gravity
