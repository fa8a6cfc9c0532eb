"""`pipeslam info`: real recordings read in place; bad inputs exit 2 with one stderr line."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from pipeslam.cli.app import main
from pipeslam.io import open_mission, write_mission
from pipeslam.types import EncoderSample, ImuSample, Message, Role


def _messages(n: int) -> Iterator[Message]:
    for k in range(n):
        t = 1_000_000_000 + k * 10_000_000
        yield Message(Role.IMU, "/imu", ImuSample(t, None, np.zeros(3), np.array([0, 0, 9.81])))
        yield Message(Role.ENCODER, "/odom", EncoderSample(t + 1, 0.01 * k))


def _row(out: str, topic: str) -> list[str]:
    line = next(line for line in out.splitlines() if line.startswith(topic + " "))
    return line.split()


@pytest.mark.parametrize(
    ("name", "imu_count", "odom_topic", "odom_count"),
    [
        ("test2.bag", 3061, "/jackal_velocity_controller/odom", 3060),
        ("test1.bag", 11865, "/husky_velocity_controller/odom", 3952),
    ],
)
def test_info_robot_localization(
    shared_data: Path,
    capsys: pytest.CaptureFixture[str],
    name: str,
    imu_count: int,
    odom_topic: str,
    odom_count: int,
) -> None:
    assert main(["info", str(shared_data / "robot_localization" / name)]) == 0
    out = capsys.readouterr().out
    imu = _row(out, "/imu/data")
    assert imu[1:3] == ["sensor_msgs/msg/Imu", str(imu_count)] and imu[5] == "imu"
    assert "orientation present" in out
    odom = _row(out, odom_topic)
    assert odom[1:3] == ["nav_msgs/msg/Odometry", str(odom_count)] and odom[5] == "encoder"


def test_info_embag_luminar(shared_data: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = shared_data / "embag" / "test.bag"
    assert main(["info", str(bag)]) == 0
    row = _row(capsys.readouterr().out, "/luminar_pointcloud")
    assert row[1:3] == ["sensor_msgs/msg/PointCloud2", "5"] and row[5] == "lidar"
    assert "time_sec/time_nsec" in " ".join(row)
    with open_mission(bag) as mission:
        scans = [m.record for m in mission.messages({Role.LIDAR})]
        stamps = [m.t_ns for m in mission.messages({Role.LIDAR})]
    assert len(scans) == 5
    period = float(np.median(np.diff(stamps)))
    for scan in scans:
        off = scan.point_offset_ns  # type: ignore[union-attr]
        # every point within one frame period of its header stamp, and the sweep spans most of it
        assert np.abs(off).max() <= period
        assert off.max() - off.min() > 0.5 * period
        assert len(scan) > 30_000  # type: ignore[arg-type]


def _fails(argv: list[str], capsys: pytest.CaptureFixture[str], pattern: str) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert pattern in err


def test_info_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    good = write_mission(tmp_path / "m.bag", "ros1", _messages(2000))
    data = good.read_bytes()
    (tmp_path / "cut.bag").write_bytes(data[: len(data) // 3])
    _fails(["info", str(tmp_path / "cut.bag")], capsys, "cut.bag: not a readable ROS bag")
    (tmp_path / "x.bag").write_text("plain text, not a bag\n" * 50)
    _fails(["info", str(tmp_path / "x.bag")], capsys, "x.bag: not a readable ROS bag")
    (tmp_path / "logs").mkdir()
    (tmp_path / "logs" / "imu.csv").write_text("# nothing but a comment\n")
    _fails(["info", str(tmp_path / "logs")], capsys, "logs: no usable stream")
    _fails(
        ["info", str(good), "--set", "lidar.extrinsic.xzy=[0, 0, 0]"],
        capsys,
        "lidar.extrinsic.xzy: unknown key",
    )


def test_info_log_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "encoder.csv").write_text("t,ticks\n0.0,0\n0.5,100\n1.0,200\n")
    assert main(["info", str(tmp_path), "--set", "encoder.ticks_per_m=100"]) == 0
    row = _row(capsys.readouterr().out, "encoder.csv")
    assert row[2:6] == ["3", "2.00", "0.00..1.00", "encoder"]
    assert "ticks / 100.0" in " ".join(row)
