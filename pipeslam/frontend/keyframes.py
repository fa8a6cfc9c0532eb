"""Aggregation of consecutive deskewed frames into keyframes.

A MID-70's rosette fills its field of view over time while a pipe robot moves
millimetres per frame, so single frames are sparse and keyframes gather
several.  Frames are kept in the odometry frame (deskewed with the predicted
motion); a keyframe closes once, since its first frame, the predicted base
has travelled ``distance_m`` (path length), turned ``rotation_deg`` (angle of
the relative rotation) or ``time_s`` has passed, all counted from the previous
keyframe (from the first frame for the first keyframe).  The closed keyframe
holds its points in the odometry frame with each point's range and frame;
:meth:`AggregatedKeyframe.to_base` moves any of them (or their voxel
centroids: a rigid motion commutes with the mean) into the base frame at the
keyframe time ``t_ns`` (the newest frame's stamp),
``p_base = T_odom_base(t_ns)⁻¹ · p_odom``, and
:meth:`AggregatedKeyframe.rays_base` gives the unit rays from the LiDAR
origin used for noise prediction, for the rows asked for only.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from pipeslam.frontend.lidar_points import rotation_angles, row_norms, transform
from pipeslam.geometry import invert

__all__ = ["AggregatedKeyframe", "KeyframeAggregator"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class AggregatedKeyframe:
    """Points of one keyframe, kept in the odometry frame.

    ``points_odom`` (N, 3) m; ``range_m`` (N,) LiDAR range of each point;
    ``frame_index`` (N,) the frame each point came from; ``origins_odom``
    (F, 3) each frame's LiDAR origin; ``T_odom_base`` (4, 4) the predicted pose
    at ``t_ns``; ``n_frames`` frames merged.
    """

    t_ns: int
    points_odom: FloatArray
    range_m: FloatArray
    frame_index: NDArray[np.int64]
    origins_odom: FloatArray
    T_odom_base: FloatArray
    n_frames: int

    def to_base(self, points_odom: FloatArray) -> FloatArray:
        """Points (K, 3) from the odometry frame into the base frame at ``t_ns``."""
        return transform(invert(self.T_odom_base), points_odom)

    def rays_base(self, rows: NDArray[np.int64]) -> FloatArray:
        """Unit rays (K, 3) from their frame's LiDAR origin to the points ``rows``, base frame."""
        rays = self.points_odom[rows] - self.origins_odom[self.frame_index[rows]]
        norms = row_norms(rays)[:, None]
        return (rays / np.where(norms > 0, norms, 1.0)) @ self.T_odom_base[:3, :3]

    @property
    def points_base(self) -> FloatArray:
        """(N, 3) all points in the base frame at ``t_ns``."""
        return self.to_base(self.points_odom)

    @property
    def ray_base(self) -> FloatArray:
        """(N, 3) unit rays of all points, base frame at ``t_ns``."""
        return self.rays_base(np.arange(len(self.points_odom)))


@dataclass
class _Frame:
    t_ns: int
    points_odom: FloatArray
    origin_odom: FloatArray
    range_m: FloatArray


@dataclass
class KeyframeAggregator:
    """Collects frames until the travel, rotation or time since the last keyframe reaches a limit."""

    distance_m: float
    rotation_deg: float
    time_s: float
    _frames: list[_Frame] = field(default_factory=list)
    _anchor_pose: FloatArray | None = None
    _anchor_t_ns: int = 0
    _last_pose: FloatArray | None = None
    _path_m: float = 0.0

    def __len__(self) -> int:
        return len(self._frames)

    def add(
        self,
        t_ns: int,
        points_odom: FloatArray,
        range_m: FloatArray,
        T_odom_lidar: FloatArray,
        T_odom_base: FloatArray,
    ) -> bool:
        """Add one deskewed frame (odometry frame); True when the keyframe should now close.

        ``T_odom_lidar`` is the LiDAR pose at the frame time (for the ray origins) and
        ``T_odom_base`` the predicted base pose at ``t_ns``.
        """
        self._frames.append(_Frame(int(t_ns), points_odom, T_odom_lidar[:3, 3].copy(), range_m))
        if self._anchor_pose is None or self._last_pose is None:
            self._anchor_pose, self._anchor_t_ns = T_odom_base, int(t_ns)
        else:
            self._path_m += float(np.linalg.norm(T_odom_base[:3, 3] - self._last_pose[:3, 3]))
        self._last_pose = T_odom_base
        rel = invert(self._anchor_pose) @ T_odom_base
        turned_deg = float(np.degrees(rotation_angles(rel[:3, :3])))
        elapsed_s = (int(t_ns) - self._anchor_t_ns) * 1e-9
        return (
            self._path_m >= self.distance_m
            or turned_deg >= self.rotation_deg
            or elapsed_s >= self.time_s
        )

    def close(self) -> AggregatedKeyframe | None:
        """The keyframe of the frames collected so far (None if empty); the aggregator restarts."""
        if not self._frames or self._last_pose is None:
            return None
        T_odom_base = self._last_pose
        sizes = [len(f.points_odom) for f in self._frames]
        keyframe = AggregatedKeyframe(
            t_ns=self._frames[-1].t_ns,
            points_odom=np.vstack([f.points_odom for f in self._frames]),
            range_m=np.concatenate([f.range_m for f in self._frames]),
            frame_index=np.repeat(np.arange(len(sizes)), sizes),
            origins_odom=np.array([f.origin_odom for f in self._frames]),
            T_odom_base=T_odom_base,
            n_frames=len(self._frames),
        )
        # the next keyframe's travel, turn and time count from this one
        self._frames, self._path_m = [], 0.0
        self._anchor_pose, self._anchor_t_ns = T_odom_base, keyframe.t_ns
        return keyframe
