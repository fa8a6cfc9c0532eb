"""write_mission: bags read back by rosbags' own readers, field by field."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from pipeslam.errors import InputError
from pipeslam.io.rosmsgs import typestore_for
from pipeslam.io.writer import write_mission
from pipeslam.types import EncoderSample, ImuSample, LidarScan, Message, RingFrame, Role

T0 = 1_700_000_000_000_000_000


def _scan(rng: np.random.Generator, t_ns: int, n: int) -> LidarScan:
    return LidarScan(
        t_ns=t_ns,
        points=rng.uniform(-5, 5, size=(n, 3)).astype(np.float32).astype(np.float64),
        point_offset_ns=np.sort(rng.integers(0, 100_000_000, size=n)),
        reflectivity=rng.integers(0, 256, size=n).astype(np.float32),
        tag=rng.integers(0, 4, size=n).astype(np.uint8),
        line=rng.integers(0, 6, size=n).astype(np.uint8),
    )


def _messages(seed: int = 3) -> Iterator[Message]:
    rng = np.random.default_rng(seed)
    for k in range(4):
        t = T0 + k * 100_000_000
        yield Message(Role.LIDAR, "/livox/lidar", _scan(rng, t, 50 + k))
        yield Message(
            Role.IMU,
            "/imu",
            ImuSample(
                t + 1,
                np.array([0.0, 0.0, np.sin(0.1 * k), np.cos(0.1 * k)]),
                rng.normal(size=3),
                rng.normal(size=3),
            ),
        )
        yield Message(Role.ENCODER, "/odom", EncoderSample(t + 2, 0.05 * k))
        radii = rng.uniform(150, 300, size=8)
        radii[k % 8] = np.nan
        yield Message(Role.RING, "/ring", RingFrame(t + 3, radii, np.arange(8) * 2 * np.pi / 8))


@pytest.mark.parametrize("fmt", ["ros1", "ros2", "mcap"])
def test_bag_is_readable_by_rosbags(tmp_path: Path, fmt: str) -> None:
    path = tmp_path / ("m.bag" if fmt == "ros1" else "m")
    write_mission(path, fmt, _messages(), lidar_msgtype="sensor_msgs/msg/PointCloud2")  # type: ignore[arg-type]
    expected = list(_messages())
    store = typestore_for(1 if fmt == "ros1" else 2)
    with AnyReader([path], default_typestore=store) as reader:
        got = list(reader.messages())
        assert [c.topic for c, _, _ in got] == [m.topic for m in expected]
        assert [t for _, t, _ in got] == [m.t_ns for m in expected]
        for (conn, _, raw), exp in zip(got, expected, strict=True):
            msg = reader.deserialize(raw, conn.msgtype)
            assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == exp.t_ns
            rec = exp.record
            if isinstance(rec, ImuSample):
                assert msg.angular_velocity.y == rec.angular_velocity[1]
                assert msg.orientation.w == rec.orientation_xyzw[3]
            elif isinstance(rec, EncoderSample):
                assert msg.pose.pose.position.x == rec.distance_m
            elif isinstance(rec, RingFrame):
                want = np.where(np.isnan(rec.radii_px), 100.0, rec.radii_px).astype(np.float32)
                np.testing.assert_array_equal(msg.ranges, want)
            elif isinstance(rec, LidarScan):
                assert msg.width == len(rec) and msg.point_step == 24


def test_existing_mission_is_replaced(tmp_path: Path) -> None:
    path = tmp_path / "m"
    write_mission(path, "ros2", _messages(1))
    write_mission(path, "ros2", _messages(2))
    with AnyReader([path], default_typestore=typestore_for(2)) as reader:
        assert reader.message_count == 16
    assert [p.name for p in tmp_path.iterdir()] == ["m"]


def test_lidar_in_log_folder_is_refused(tmp_path: Path) -> None:
    with pytest.raises(
        InputError, match="/livox/lidar: a log folder holds ring, encoder and IMU rows only"
    ):
        write_mission(tmp_path / "logs", "logs", _messages(), ticks_per_m=1000.0)
    assert list(tmp_path.iterdir()) == []


def test_joint_state_needs_radius(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="JointState encoder messages needs wheel_radius_m"):
        write_mission(
            tmp_path / "m.bag", "ros1", _messages(), encoder_msgtype="sensor_msgs/msg/JointState"
        )
