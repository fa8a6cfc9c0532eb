"""Aggregation of consecutive deskewed frames into keyframes.

A MID-70's rosette fills its field of view over time while a pipe robot moves
millimetres per frame, so single frames are sparse and keyframes gather
several.  Frames are kept in the odometry frame (deskewed with the predicted
motion); a keyframe closes once, since its first frame, the predicted base
has travelled ``distance_m`` (path length), turned ``rotation_deg`` (angle of
the relative rotation) or ``time_s`` has passed, all counted from the previous
keyframe (from the first frame for the first keyframe).  Its points are then
expressed in the base frame at the keyframe time ``t_ns`` (the newest frame's
stamp): ``p_base = T_odom_base(t_ns)⁻¹ · p_odom``, together with each point's
range and the unit ray from the LiDAR origin (same frame) used for noise
prediction.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from pipeslam.frontend.lidar_points import row_norms, transform
from pipeslam.geometry import invert, so3_log

__all__ = ["AggregatedKeyframe", "KeyframeAggregator"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class AggregatedKeyframe:
    """Points of one keyframe in the base frame at ``t_ns``.

    ``points_base`` (N, 3) m; ``range_m`` (N,) LiDAR range of each point;
    ``ray_base`` (N, 3) unit ray directions (base frame at ``t_ns``);
    ``T_odom_base`` (4, 4) the predicted pose at ``t_ns``; ``n_frames`` frames merged.
    """

    t_ns: int
    points_base: FloatArray
    range_m: FloatArray
    ray_base: FloatArray
    T_odom_base: FloatArray
    n_frames: int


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
        turned_deg = float(np.degrees(np.linalg.norm(so3_log(rel[:3, :3]))))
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
        T_base_odom = invert(T_odom_base)
        points = transform(T_base_odom, np.vstack([f.points_odom for f in self._frames]))
        origins = np.repeat(
            transform(T_base_odom, np.array([f.origin_odom for f in self._frames])),
            [len(f.points_odom) for f in self._frames],
            axis=0,
        )
        rays = points - origins
        norms = row_norms(rays)[:, None]
        keyframe = AggregatedKeyframe(
            t_ns=self._frames[-1].t_ns,
            points_base=points,
            range_m=np.concatenate([f.range_m for f in self._frames]),
            ray_base=rays / np.where(norms > 0, norms, 1.0),
            T_odom_base=T_odom_base,
            n_frames=len(self._frames),
        )
        # the next keyframe's travel, turn and time count from this one
        self._frames, self._path_m = [], 0.0
        self._anchor_pose, self._anchor_t_ns = T_odom_base, keyframe.t_ns
        return keyframe
