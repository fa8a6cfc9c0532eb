"""The map a dead-reckoned trajectory makes: every scan or ring placed by the odometry.

This is the ``odometry`` baseline's map (and the LiDAR paper's "cylinder fit
over a dead-reckoned map"): LiDAR scans are preprocessed and deskewed with
the dead-reckoned poses; ring frames are triangulated and placed at the
dead-reckoned pose of their stamp.  No registration, no graph.

The map is one voxel grid (:class:`~pipeslam.baselines.common.MapAccumulator`,
as the scan-registration baselines keep theirs), so its memory is that of
the pipe's wall, not of every scan (a map of every scan reached 4.9 GB on a
22 m sewer mission).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from numpy.typing import NDArray

from pipeslam.baselines.common import MapAccumulator
from pipeslam.config import PipeslamConfig
from pipeslam.estimation.deadreckoning import DeadReckoning
from pipeslam.frontend.deskew import deskew_to_odom
from pipeslam.frontend.lidar_preprocess import preprocess_scan
from pipeslam.types import LidarScan, RingFrame

__all__ = ["dead_reckoned_map"]

_IDENTITY = np.eye(4)  # deskewed LiDAR points are already in the map (odometry) frame


def dead_reckoned_map(
    records: Iterable[LidarScan | RingFrame],
    dead_reckoning: DeadReckoning,
    config: PipeslamConfig,
    pose_t_ns: NDArray[np.int64],
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Points (M, 3) in the map frame and, for each, the index of a pose in ``pose_t_ns`` that saw it.

    Each scan's points are voxelised to ``estimator.map_voxel_m`` (so the
    map's density matches the graph method's) and merged into one map-frame
    grid of those voxels: a voxel's point is the mean of the scans' points
    in it, its pose the last one (nearest to the record's stamp) that saw it.
    """
    grid = MapAccumulator(config.estimator.map_voxel_m)
    ring = None
    T_base_ring = config.ring.extrinsic.T_base_sensor
    T_base_lidar = config.lidar.extrinsic.T_base_sensor
    for record in records:
        nearest = int(np.clip(np.searchsorted(pose_t_ns, record.t_ns), 0, len(pose_t_ns) - 1))
        if isinstance(record, LidarScan):
            clean = preprocess_scan(record, config)
            if len(clean.points_lidar):
                points_map = deskew_to_odom(
                    clean.points_lidar, clean.point_t_ns, dead_reckoning.poses_at, T_base_lidar
                )
                grid.add(nearest, _IDENTITY, points_map)
            continue
        if ring is None:
            from pipeslam.frontend.ring import RingFrontend

            ring = RingFrontend(config)
        meas = ring.process(record)
        if meas is not None:
            T_map_base = dead_reckoning.poses_at(np.array([record.t_ns]))[0]
            grid.add(nearest, T_map_base @ T_base_ring, meas.points_ring[~meas.reflection_mask])
    return grid.result()
