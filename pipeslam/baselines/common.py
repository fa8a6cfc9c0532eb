"""Small pieces both LiDAR baselines share: the map frame and the map cloud."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from pipeslam.frontend.lidar_preprocess import voxel_downsample
from pipeslam.geometry import make_transform, matrix_from_rpy, rpy_from_matrix, transform_points

__all__ = ["MapAccumulator", "level_first_pose"]

FloatArray = NDArray[np.float64]


def level_first_pose(T_odom_base0: NDArray) -> FloatArray:
    """``T_map_base`` of the first pose: at the origin, its roll and pitch kept, yaw 0.

    The map frame (docs/architecture.md) has its origin at the first base
    position, z up along gravity and x the horizontal projection of the first
    base x axis; so only the first pose's roll and pitch survive.
    """
    roll, pitch, _ = rpy_from_matrix(np.asarray(T_odom_base0, dtype=float)[:3, :3])
    return make_transform(matrix_from_rpy([roll, pitch, 0.0]), np.zeros(3))


class MapAccumulator:
    """Collects each pose's points in the map frame, voxelised per pose to ``voxel_m``."""

    def __init__(self, voxel_m: float) -> None:
        self.voxel_m = voxel_m
        self._points: list[FloatArray] = []
        self._index: list[NDArray[np.int64]] = []

    def add(self, pose_index: int, T_map_frame: FloatArray, points_frame: FloatArray) -> None:
        """Add points (N, 3) given in a frame posed at ``T_map_frame``, seen from pose ``pose_index``."""
        pts = voxel_downsample(transform_points(T_map_frame, points_frame), self.voxel_m)
        self._points.append(pts)
        self._index.append(np.full(len(pts), pose_index, dtype=np.int64))

    def result(self) -> tuple[FloatArray, NDArray[np.int64]]:
        """All points (M, 3) in the map frame and the pose index (M,) each was seen from."""
        if not self._points:
            return np.zeros((0, 3)), np.zeros(0, dtype=np.int64)
        return np.vstack(self._points), np.concatenate(self._index)
