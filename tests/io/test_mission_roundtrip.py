"""Missions written by write_mission and read back by open_mission: values, stamps, order."""

from __future__ import annotations

import types
from pathlib import Path

import numpy as np
import pytest
from io_mission_factory import RING_N, T0, mission_messages

from pipeslam.config import load_config
from pipeslam.io import open_mission, write_mission
from pipeslam.types import EncoderSample, ImuSample, LidarScan, Message, RingFrame, Role

LIDAR_TYPES = [
    "livox_ros_driver/msg/CustomMsg",
    "livox_ros_driver2/msg/CustomMsg",
    "sensor_msgs/msg/PointCloud2",
]


def _assert_same(got: Message, exp: Message, radius: float | None = None) -> None:
    assert (got.role, got.topic, got.t_ns) == (exp.role, exp.topic, exp.t_ns)
    g, e = got.record, exp.record
    assert type(g) is type(e)
    if isinstance(e, LidarScan):
        assert isinstance(g, LidarScan)
        np.testing.assert_array_equal(g.points, e.points)
        np.testing.assert_array_equal(g.point_offset_ns, e.point_offset_ns)
        np.testing.assert_array_equal(g.reflectivity, e.reflectivity)
        np.testing.assert_array_equal(g.tag, e.tag)
        np.testing.assert_array_equal(g.line, e.line)
        assert g.dropped_nan == 0
    elif isinstance(e, ImuSample):
        assert isinstance(g, ImuSample)
        if e.orientation_xyzw is None:
            assert g.orientation_xyzw is None
        else:
            np.testing.assert_array_equal(g.orientation_xyzw, e.orientation_xyzw)
        np.testing.assert_array_equal(g.angular_velocity, e.angular_velocity)
        np.testing.assert_array_equal(g.linear_acceleration, e.linear_acceleration)
    elif isinstance(e, EncoderSample):
        assert isinstance(g, EncoderSample)
        assert g.distance_m == pytest.approx(e.distance_m, abs=1e-12)
    elif isinstance(e, RingFrame):
        assert isinstance(g, RingFrame)
        np.testing.assert_array_equal(g.radii_px, e.radii_px)  # NaN == NaN here
        np.testing.assert_allclose(g.angles_rad, e.angles_rad, atol=1e-6)


@pytest.mark.parametrize("fmt", ["ros1", "ros2", "mcap"])
@pytest.mark.parametrize("lidar_msgtype", LIDAR_TYPES)
def test_bag_round_trip(tmp_path: Path, fmt: str, lidar_msgtype: str) -> None:
    path = tmp_path / ("m.bag" if fmt == "ros1" else "m")
    write_mission(path, fmt, mission_messages(7), lidar_msgtype=lidar_msgtype)  # type: ignore[arg-type]
    with open_mission(path) as mission:
        assert mission.kind == ("ros1" if fmt == "ros1" else "ros2")
        by_topic = {s.topic: s for s in mission.streams}
        assert by_topic["/lidar"].msgtype == lidar_msgtype
        assert {t: s.role for t, s in by_topic.items()} == {
            "/lidar": Role.LIDAR,
            "/imu": Role.IMU,
            "/odom": Role.ENCODER,
            "/ring": Role.RING,
        }
        assert all(s.count == 5 for s in mission.streams)
        # spans are bag times (= stamps here): first frame at T0 + offset, last 0.4 s later
        for offset, topic in enumerate(["/lidar", "/imu", "/odom", "/ring"]):
            assert (by_topic[topic].start_ns, by_topic[topic].end_ns) == (
                T0 + offset,
                T0 + offset + 400_000_000,
            )
            assert by_topic[topic].rate_hz == pytest.approx(10.0)
        it = mission.messages()
        assert isinstance(it, types.GeneratorType)
        got = list(it)
    expected = list(mission_messages(7))
    assert len(got) == len(expected)
    for g, e in zip(got, expected, strict=True):
        _assert_same(g, e)


@pytest.mark.parametrize("fmt", ["ros1", "ros2"])
def test_joint_state_encoder(tmp_path: Path, fmt: str) -> None:
    path = tmp_path / ("m.bag" if fmt == "ros1" else "m")
    write_mission(
        path,
        fmt,  # type: ignore[arg-type]
        mission_messages(8),
        encoder_msgtype="sensor_msgs/msg/JointState",
        wheel_radius_m=0.07,
    )
    config = load_config(overrides=["encoder.wheel_radius_m=0.07"])
    with open_mission(path, config) as mission:
        got = list(mission.messages({Role.ENCODER}))
    expected = [m for m in mission_messages(8) if m.role is Role.ENCODER]
    for g, e in zip(got, expected, strict=True):
        _assert_same(g, e)
    assert got[-1].record.distance_m == pytest.approx(0.3125, abs=1e-12)  # type: ignore[union-attr]


def test_roles_filter_and_single_file(tmp_path: Path) -> None:
    folder = tmp_path / "m"
    write_mission(folder, "ros2", mission_messages(9))
    (db3,) = folder.glob("*.db3")
    with open_mission(db3) as mission:
        got = list(mission.messages({Role.IMU, Role.RING}))
    assert [m.topic for m in got] == ["/imu", "/ring"] * 5
    assert all(len(m.record.radii_px) == RING_N for m in got if m.role is Role.RING)  # type: ignore[union-attr]


@pytest.mark.parametrize("sentinel", [100.0, -1.0])
def test_ring_sentinel_frames(tmp_path: Path, sentinel: float) -> None:
    angles = np.arange(4) * (np.pi / 2)
    frames = [
        RingFrame(10, np.array([200.0, np.nan, 0.0, 210.25]), angles),
        RingFrame(
            20, np.full(4, np.nan), angles
        ),  # no laser seen at all: a frame of NaN, not an error
    ]
    messages = [Message(Role.RING, "/ring", f) for f in frames]
    path = write_mission(tmp_path / "m.bag", "ros1", messages, ring_invalid_value=sentinel)
    config = load_config(overrides=[f"ring.invalid_value={sentinel}"])
    with open_mission(path, config) as mission:
        got = [m.record.radii_px for m in mission.messages()]  # type: ignore[union-attr]
    np.testing.assert_array_equal(got[0], [200.0, np.nan, np.nan, 210.25])
    assert np.isnan(got[1]).all() and got[1].shape == (4,)
