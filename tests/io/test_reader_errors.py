"""Reader cases beyond round trips: bad inputs (one-line errors naming file, topic or key), topic choice, camera refs."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from io_mission_factory import mission_messages
from rosbags.rosbag2 import Writer

from pipeslam.config import load_config
from pipeslam.errors import ConfigError, InputError
from pipeslam.io import find_mission_config, open_mission, resolve_mission_path, write_mission
from pipeslam.io.records import imu_to_msg
from pipeslam.io.rosmsgs import typestore_for
from pipeslam.types import ImageRef, ImuSample, Role

STORE = typestore_for(2)


def _imu_msg(t_ns: int) -> Any:
    return imu_to_msg(ImuSample(t_ns, None, np.zeros(3), np.array([0.0, 0.0, 9.81])), STORE)


def _raw_bag(path: Path, entries: list[tuple[str, str, int, Any]]) -> Path:
    """A ROS 2 bag of (topic, msgtype, bag time, message) written by rosbags directly."""
    with Writer(path, version=8) as writer:
        conns: dict[str, Any] = {}
        for topic, msgtype, t, msg in entries:
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msgtype, typestore=STORE)
            writer.write(conns[topic], t, STORE.serialize_cdr(msg, msgtype))
    return path


def test_missing_and_non_mission_paths(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"nope\.bag: no such file or folder"):
        open_mission(tmp_path / "nope.bag")
    (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(InputError, match=r"notes\.txt: not a mission \(expected a \.bag"):
        open_mission(tmp_path / "notes.txt")
    (tmp_path / "fake.bag").write_bytes(b"not a bag at all" * 64)
    with pytest.raises(InputError, match=r"fake\.bag: not a readable ROS bag \(.+\)$"):
        open_mission(tmp_path / "fake.bag")
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match=r"empty: folder holds neither a ROS 2 bag"):
        open_mission(tmp_path / "empty")


@pytest.mark.parametrize("fmt", ["ros1", "ros2", "mcap"])
def test_truncated_bag(tmp_path: Path, fmt: str) -> None:
    path = write_mission(
        tmp_path / ("m.bag" if fmt == "ros1" else "m"), fmt, mission_messages(1, 30)
    )  # type: ignore[arg-type]
    file = (
        path if fmt == "ros1" else next(p for p in path.iterdir() if p.suffix in (".db3", ".mcap"))
    )
    data = file.read_bytes()
    cut = tmp_path / f"cut{file.suffix}"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError, match=rf"cut\{file.suffix}: not a readable ROS bag \(.+\)$"):
        with open_mission(cut) as mission:
            list(mission.messages())


def test_no_usable_stream(tmp_path: Path) -> None:
    msg = STORE.types["std_msgs/msg/String"](data="hi")
    bag = _raw_bag(tmp_path / "b", [("/chatter", "std_msgs/msg/String", 1, msg)])
    with pytest.raises(InputError, match=r"b: no usable stream \(topics: /chatter\)"):
        open_mission(bag)


def test_several_topics_of_one_role(tmp_path: Path) -> None:
    bag = _raw_bag(
        tmp_path / "b",
        [
            ("/imu_a", "sensor_msgs/msg/Imu", 10, _imu_msg(10)),
            ("/imu_b", "sensor_msgs/msg/Imu", 20, _imu_msg(20)),
        ],
    )
    with open_mission(bag) as mission:
        assert [s.role for s in mission.streams] == [Role.IMU, Role.IMU]
        with pytest.raises(
            ConfigError, match=r"2 imu topics \(/imu_a, /imu_b\): set imu\.topic to one of them"
        ):
            mission.messages({Role.IMU})
    with open_mission(bag, load_config(overrides=["imu.topic=/imu_b"])) as mission:
        assert [m.topic for m in mission.messages()] == ["/imu_b"]
        assert list(mission.messages({Role.LIDAR})) == []  # no LiDAR stream: nothing, not everything
        assert {s.topic: s.role for s in mission.streams} == {
            "/imu_a": Role.UNUSED,
            "/imu_b": Role.IMU,
        }
    with pytest.raises(
        InputError, match=r"imu\.topic '/imu_c' is not in .*b \(topics: /imu_a, /imu_b\)"
    ):
        open_mission(bag, load_config(overrides=["imu.topic=/imu_c"]))
    with pytest.raises(InputError, match=r"lidar\.topic '/imu_a' in .*b is not a lidar stream"):
        open_mission(bag, load_config(overrides=["lidar.topic=/imu_a"]))


@pytest.mark.parametrize("mode", ["skip", "stop"])
def test_time_going_backwards(tmp_path: Path, mode: str, caplog: pytest.LogCaptureFixture) -> None:
    stamps = [100, 200, 150, 300]  # header stamps; bag times increase
    bag = _raw_bag(
        tmp_path / "b",
        [("/imu", "sensor_msgs/msg/Imu", 10 * (i + 1), _imu_msg(s)) for i, s in enumerate(stamps)],
    )
    config = load_config(overrides=[f"reader.on_time_backwards={mode}"])
    with open_mission(bag, config) as mission:
        if mode == "stop":
            with pytest.raises(
                InputError, match=r"/imu: stamp 150 ns is before the previous 200 ns \(reader"
            ):
                list(mission.messages())
        else:
            with caplog.at_level(logging.WARNING):
                assert [m.t_ns for m in mission.messages()] == [100, 200, 300]
            assert mission.skipped == {"/imu": 1}
            assert "/imu: stamp 150 ns is before the previous 200 ns; skipped" in caplog.text


def test_joint_state_without_radius(tmp_path: Path) -> None:
    bag = write_mission(
        tmp_path / "m.bag",
        "ros1",
        mission_messages(2),
        encoder_msgtype="sensor_msgs/msg/JointState",
        wheel_radius_m=0.1,
    )
    with pytest.raises(
        ConfigError, match=r"encoder\.wheel_radius_m is needed to read JointState topic '/odom'"
    ):
        open_mission(bag)


def test_config_typo() -> None:
    with pytest.raises(ConfigError, match=r"lidar\.extrinsic\.xzy: unknown key"):
        load_config(overrides=["lidar.extrinsic.xzy=[0, 0, 0]"])


def test_simulate_folder_and_mission_config(tmp_path: Path) -> None:
    write_mission(tmp_path / "mission", "ros2", mission_messages(3))
    (tmp_path / "mission.yaml").write_text("encoder:\n  ticks_per_m: 500.0\n")
    assert resolve_mission_path(tmp_path) == tmp_path / "mission"
    assert find_mission_config(tmp_path) == {"encoder": {"ticks_per_m": 500.0}}
    with open_mission(tmp_path) as mission:
        assert mission.path == tmp_path / "mission"
        assert mission.config.encoder.ticks_per_m == 500.0
    (tmp_path / "mission.yaml").write_text("encoder: [unclosed\n")
    with pytest.raises(ConfigError, match=r"mission\.yaml: not valid YAML"):
        find_mission_config(tmp_path / "mission")


def test_camera_images_kept_by_reference(tmp_path: Path) -> None:
    t = STORE.types
    hdr = t["std_msgs/msg/Header"](
        stamp=t["builtin_interfaces/msg/Time"](sec=1, nanosec=5), frame_id="cam"
    )
    image = t["sensor_msgs/msg/Image"](
        header=hdr,
        height=2,
        width=3,
        encoding="rgb8",
        is_bigendian=0,
        step=9,
        data=np.zeros(18, np.uint8),
    )
    jpeg = t["sensor_msgs/msg/CompressedImage"](
        header=hdr, format="jpeg", data=np.zeros(10, np.uint8)
    )
    bag = _raw_bag(
        tmp_path / "b",
        [
            ("/cam/raw", "sensor_msgs/msg/Image", 1, image),
            ("/cam/jpeg", "sensor_msgs/msg/CompressedImage", 2, jpeg),
            ("/cam/raw", "sensor_msgs/msg/Image", 3, image),
        ],
    )
    with open_mission(bag, load_config(overrides=["camera.topic=/cam/raw"])) as mission:
        refs = [m.record for m in mission.messages({Role.CAMERA})]
    assert refs == [ImageRef(1_000_000_005, "/cam/raw", i, "rgb8", 3, 2) for i in range(2)]
    with open_mission(bag, load_config(overrides=["camera.topic=/cam/jpeg"])) as mission:
        assert [m.record for m in mission.messages()] == [
            ImageRef(1_000_000_005, "/cam/jpeg", 0, "jpeg")
        ]
