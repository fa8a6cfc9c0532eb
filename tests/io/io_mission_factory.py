"""Missions built inside the tests: every record type, seeded, with known values."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from pipeslam.types import EncoderSample, ImuSample, LidarScan, Message, RingFrame, Role

T0 = 1_700_000_000_000_000_000
RING_N = 16


def lidar_scan(rng: np.random.Generator, t_ns: int, n: int, negative: bool = False) -> LidarScan:
    """A frame whose values survive float32/uint8 storage exactly."""
    low = -50_000_000 if negative else 0
    return LidarScan(
        t_ns=t_ns,
        points=rng.uniform(-5, 5, size=(n, 3)).astype(np.float32).astype(np.float64),
        point_offset_ns=np.sort(rng.integers(low, 100_000_000, size=n)),
        reflectivity=rng.integers(0, 256, size=n).astype(np.float32),
        tag=rng.integers(0, 4, size=n).astype(np.uint8),
        line=rng.integers(0, 6, size=n).astype(np.uint8),
    )


def mission_messages(seed: int, frames: int = 5, with_lidar: bool = True) -> Iterator[Message]:
    """Time-ordered LiDAR, IMU (with and without orientation), encoder (forth and back), ring."""
    rng = np.random.default_rng(seed)
    distance = 0.0
    for k in range(frames):
        t = T0 + k * 100_000_000
        if with_lidar:
            yield Message(Role.LIDAR, "/lidar", lidar_scan(rng, t, 40 + k, negative=k % 2 == 1))
        yaw = 0.3 * k
        q = np.array([0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2)])
        yield Message(
            Role.IMU,
            "/imu",
            ImuSample(t + 1, q if k != 2 else None, rng.normal(size=3), rng.normal(size=3)),
        )
        yield Message(Role.ENCODER, "/odom", EncoderSample(t + 2, distance))
        distance += 0.125 if k != 3 else -0.0625
        radii = rng.integers(150, 300, size=RING_N).astype(np.float64) + 0.5
        radii[k % RING_N] = np.nan
        angles = np.arange(RING_N) * (2 * np.pi / RING_N)
        yield Message(Role.RING, "/ring", RingFrame(t + 3, radii, angles))
