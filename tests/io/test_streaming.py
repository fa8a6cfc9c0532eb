"""Reading and writing stream: peak memory does not grow with the number of clouds in a bag."""

from __future__ import annotations

import tracemalloc
import types
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from pipeslam.io import open_mission, write_mission
from pipeslam.types import LidarScan, Message, Role

N_POINTS = 30_000
CLOUD_BYTES = N_POINTS * (3 * 8 + 8)  # one decoded cloud: float64 points + int64 offsets


def _clouds(n_frames: int) -> Iterator[Message]:
    rng = np.random.default_rng(11)
    points = rng.uniform(-5, 5, size=(N_POINTS, 3)).astype(np.float32).astype(np.float64)
    offsets = np.arange(N_POINTS, dtype=np.int64) * 1000
    for k in range(n_frames):
        yield Message(
            Role.LIDAR, "/points", LidarScan(1_000_000_000 + k * 100_000_000, points + k, offsets)
        )


def _peaks(path: Path, fmt: str, msgtype: str, n_frames: int) -> tuple[int, int]:
    """(write peak, read peak) in bytes, traced by tracemalloc."""
    base = next(_clouds(1)).record.points[0, 0]  # type: ignore[union-attr]
    tracemalloc.start()
    try:
        write_mission(path, fmt, _clouds(n_frames), lidar_msgtype=msgtype)  # type: ignore[arg-type]
        _, write_peak = tracemalloc.get_traced_memory()
        tracemalloc.reset_peak()
        with open_mission(path) as mission:
            it = mission.messages({Role.LIDAR})
            assert isinstance(it, types.GeneratorType)
            seen = 0
            for k, message in enumerate(it):
                scan = message.record
                assert isinstance(scan, LidarScan) and len(scan) == N_POINTS
                assert scan.points[0, 0] == pytest.approx(base + k, abs=1e-5)  # float32 on the wire
                assert message.t_ns == 1_000_000_000 + k * 100_000_000
                seen += 1
            assert seen == n_frames
        _, read_peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return write_peak, read_peak


@pytest.mark.parametrize(
    ("fmt", "msgtype"),
    [("ros1", "livox_ros_driver2/msg/CustomMsg"), ("ros2", "sensor_msgs/msg/PointCloud2")],
)
def test_peak_memory_independent_of_bag_size(tmp_path: Path, fmt: str, msgtype: str) -> None:
    small = _peaks(tmp_path / ("s.bag" if fmt == "ros1" else "s"), fmt, msgtype, 6)
    large = _peaks(tmp_path / ("l.bag" if fmt == "ros1" else "l"), fmt, msgtype, 24)
    for s, big in zip(small, large, strict=True):
        # 4x the clouds: the peak may not grow by more than ~2 clouds (allocator noise)
        assert big < s + 2 * CLOUD_BYTES, (small, large)
        assert big < 12 * CLOUD_BYTES, (small, large)  # far below the 24 clouds of the bag
