"""The map a dead-reckoned trajectory makes: every scan or ring placed by the odometry.

This is the ``odometry`` baseline's map (and the LiDAR paper's "cylinder fit
over a dead-reckoned map"): LiDAR scans are preprocessed and deskewed with
the dead-reckoned poses; ring frames are triangulated and placed at the
dead-reckoned pose of their stamp.  No registration, no graph.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from numpy.typing import NDArray

from pipeslam.config import PipeslamConfig
from pipeslam.estimation.deadreckoning import DeadReckoning
from pipeslam.frontend.deskew import deskew_to_odom
from pipeslam.frontend.lidar_preprocess import preprocess_scan, voxel_downsample
from pipeslam.geometry import transform_points
from pipeslam.types import LidarScan, RingFrame

__all__ = ["dead_reckoned_map"]


def dead_reckoned_map(
    records: Iterable[LidarScan | RingFrame],
    dead_reckoning: DeadReckoning,
    config: PipeslamConfig,
    pose_t_ns: NDArray[np.int64],
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Points (N, 3) in the map frame and, for each, the index of the nearest pose in ``pose_t_ns``.

    Each scan's points are voxelised to ``estimator.map_voxel_m`` so the map's
    density matches the graph method's.
    """
    voxel = config.estimator.map_voxel_m
    clouds: list[NDArray[np.float64]] = []
    index: list[NDArray[np.int64]] = []
    ring = None
    T_base_ring = config.ring.extrinsic.T_base_sensor
    T_base_lidar = config.lidar.extrinsic.T_base_sensor
    for record in records:
        if isinstance(record, LidarScan):
            clean = preprocess_scan(record, config)
            if not len(clean.points_lidar):
                continue
            points = deskew_to_odom(clean.points_lidar, clean.point_t_ns, dead_reckoning.poses_at, T_base_lidar)
        else:
            if ring is None:
                from pipeslam.frontend.ring import RingFrontend

                ring = RingFrontend(config)
            meas = ring.process(record)
            if meas is None:
                continue
            keep = ~meas.reflection_mask
            T_map_base = dead_reckoning.poses_at(np.array([record.t_ns]))[0]
            points = transform_points(T_map_base @ T_base_ring, meas.points_ring[keep])
        points = voxel_downsample(points, voxel)
        clouds.append(points)
        nearest = int(np.clip(np.searchsorted(pose_t_ns, record.t_ns), 0, len(pose_t_ns) - 1))
        index.append(np.full(len(points), nearest, dtype=np.int64))
    if not clouds:
        return np.zeros((0, 3)), np.zeros(0, dtype=np.int64)
    return np.vstack(clouds), np.concatenate(index)
