"""Small pieces both LiDAR baselines share: their input scans, the map frame and the map cloud."""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from pipeslam.baselines.ring_scans import DEFAULT_FRAMES_PER_SCAN, ring_scans
from pipeslam.config import PipeslamConfig
from pipeslam.errors import InputError
from pipeslam.frontend.deskew import PosesAt
from pipeslam.frontend.lidar_preprocess import voxel_downsample, voxel_downsample_indexed
from pipeslam.geometry import make_transform, matrix_from_rpy, rpy_from_matrix, transform_points
from pipeslam.types import LidarScan, RingFrame

__all__ = ["MapAccumulator", "ScanSource", "level_first_pose", "scan_source"]

FloatArray = NDArray[np.float64]


@dataclass(slots=True)
class ScanSource:
    """The point-cloud scans a LiDAR baseline registers, in the sensor frame.

    ``sensor`` is ``"lidar"`` (raw LiDAR scans: tags, range gates and deskew
    apply) or ``"ring"`` (stacked, encoder-placed ring frames:
    :mod:`pipeslam.baselines.ring_scans`); ``T_base_sensor`` (4, 4) the
    extrinsic of the frame the scans' points are in.
    """

    sensor: Literal["lidar", "ring"]
    T_base_sensor: FloatArray
    scans: Iterator[LidarScan]


def scan_source(
    records: Iterable[LidarScan | RingFrame],
    config: PipeslamConfig,
    poses_at: PosesAt | None = None,
    *,
    frames_per_scan: int = DEFAULT_FRAMES_PER_SCAN,
) -> ScanSource:
    """LiDAR scans as they are, or ring frames stacked into scans (the first record decides).

    Ring frames need ``poses_at`` (the encoder + IMU ``T_odom_base`` at given
    times) to be placed; raises :class:`InputError` without it.  An empty
    ``records`` gives an empty LiDAR source.
    """
    it = iter(records)
    first = next(it, None)
    if first is None:
        return ScanSource("lidar", config.lidar.extrinsic.T_base_sensor, iter(()))
    chained = itertools.chain([first], it)
    if isinstance(first, RingFrame):
        if poses_at is None:
            raise InputError(
                "ring frames: a LiDAR baseline needs the encoder + IMU poses (poses_at) to stack them"
            )
        scans = ring_scans(chained, poses_at, config, frames_per_scan=frames_per_scan)  # type: ignore[arg-type]
        return ScanSource("ring", config.ring.extrinsic.T_base_sensor, scans)
    return ScanSource("lidar", config.lidar.extrinsic.T_base_sensor, chained)  # type: ignore[arg-type]


def level_first_pose(T_odom_base0: NDArray) -> FloatArray:
    """``T_map_base`` of the first pose: at the origin, its roll and pitch kept, yaw 0.

    The map frame (docs/architecture.md) has its origin at the first base
    position, z up along gravity and x the horizontal projection of the first
    base x axis; so only the first pose's roll and pitch survive.
    """
    roll, pitch, _ = rpy_from_matrix(np.asarray(T_odom_base0, dtype=float)[:3, :3])
    return make_transform(matrix_from_rpy([roll, pitch, 0.0]), np.zeros(3))


class MapAccumulator:
    """The map cloud of a scan-registration baseline: every pose's points in one voxel grid.

    Each pose's points are voxelised to ``voxel_m`` on their own, then merged
    into one map-frame grid of the same voxels (what a user of a LiDAR
    odometry would do with its registered scans): a voxel's point is the
    mean of the per-pose points in it, and its pose index the **last** pose
    that saw it (the nearest, for a sensor looking ahead).  Pending points are
    merged whenever they exceed ``compact_points``, so memory stays that of
    the map, not of every scan.
    """

    def __init__(self, voxel_m: float, *, compact_points: int = 1_000_000) -> None:
        self.voxel_m = voxel_m
        self.compact_points = compact_points
        self._points: list[FloatArray] = []
        self._weight: list[FloatArray] = []
        self._index: list[NDArray[np.int64]] = []
        self._pending = 0

    def add(self, pose_index: int, T_map_frame: FloatArray, points_frame: FloatArray) -> None:
        """Add points (N, 3) given in a frame posed at ``T_map_frame``, seen from pose ``pose_index``."""
        pts = voxel_downsample(transform_points(T_map_frame, points_frame), self.voxel_m)
        self._points.append(pts)
        self._weight.append(np.ones(len(pts)))
        self._index.append(np.full(len(pts), pose_index, dtype=np.int64))
        self._pending += len(pts)
        if self._pending > self.compact_points:
            self._compact()

    def _compact(self) -> None:
        """Merge everything into one point per voxel: weighted mean, last pose index."""
        points, weight, index = (
            np.vstack(self._points),
            np.concatenate(self._weight),
            np.concatenate(self._index),
        )
        _, voxel = voxel_downsample_indexed(points, self.voxel_m)
        n = int(voxel.max()) + 1
        total = np.bincount(voxel, weight, n).astype(float)
        merged = (
            np.column_stack([np.bincount(voxel, weight * points[:, k], n) for k in range(3)])
            / total[:, None]
        )
        last = np.zeros(n, dtype=np.int64)
        np.maximum.at(last, voxel, index)
        self._points, self._weight, self._index = [merged], [total], [last]
        self._pending = 0

    def result(self) -> tuple[FloatArray, NDArray[np.int64]]:
        """The map points (M, 3) in the map frame and the pose index (M,) of each (see the class)."""
        if not self._points:
            return np.zeros((0, 3)), np.zeros(0, dtype=np.int64)
        self._compact()
        return self._points[0], self._index[0]
