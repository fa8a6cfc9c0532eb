"""KISS-ICP odometry alone, as a user would run it, set up for a pipe.

KISS-ICP 1.3.0's defaults are tuned for cars: a voxel of ``max_range/100``
(8 cm at 8 m, a quarter of a small pipe's radius) and an adaptive threshold
that only learns from frames that moved more than ``min_motion_th = 0.1 m``,
while a pipe robot moves millimetres to centimetres per scan, so the
threshold would stay at its 2 m initial value for the whole mission.  Here:

* ``data.min_range``/``max_range`` from ``config.lidar``, deskew on (KISS-ICP's
  own constant-velocity model, per-point times normalised to [0, 1] per frame);
* ``mapping.voxel_size`` from the pipe's size seen in the first scan:
  ``median(√(y² + z²)) / 6`` of its points in the LiDAR frame (≈ R/6 when the
  LiDAR looks along the pipe), unless ``voxel_m`` is given;
* ``adaptive_threshold.initial_threshold = 2 · voxel`` and
  ``min_motion_th = min_motion_m`` (default 2 mm, below a pipe robot's
  per-scan step), so the threshold adapts to the real motion.

Livox low-confidence tags are dropped (``config.lidar.keep_tags``) as any user
would.  The LiDAR trajectory (KISS-ICP's frame = the first LiDAR pose) is
turned into base poses with the extrinsic:
``T_map_base,k = T_map_base,0 · T_base_lidar · T_l0_lk · T_base_lidar⁻¹``.
"""

from __future__ import annotations

import time
from collections.abc import Iterable

import numpy as np
from kiss_icp.config import KISSConfig
from kiss_icp.kiss_icp import KissICP
from numpy.typing import NDArray

from pipeslam.baselines.common import MapAccumulator
from pipeslam.config import PipeslamConfig
from pipeslam.errors import InputError
from pipeslam.frontend.lidar_preprocess import tag_mask
from pipeslam.geometry import invert
from pipeslam.products import RunProducts
from pipeslam.types import LidarScan, Trajectory

__all__ = ["kiss_icp_config", "run_kiss_icp"]


def kiss_icp_config(
    config: PipeslamConfig, voxel_m: float, *, min_motion_m: float = 0.002
) -> KISSConfig:
    """The KISS-ICP configuration used for pipes (see the module docstring)."""
    kiss = KISSConfig()
    kiss.data.min_range = config.lidar.min_range_m
    kiss.data.max_range = config.lidar.max_range_m
    kiss.data.deskew = True
    kiss.mapping.voxel_size = voxel_m
    kiss.adaptive_threshold.initial_threshold = 2.0 * voxel_m
    kiss.adaptive_threshold.min_motion_th = min_motion_m
    return kiss


def _pipe_voxel(points_lidar: NDArray) -> float:
    radial = np.hypot(points_lidar[:, 1], points_lidar[:, 2])
    return float(np.clip(np.median(radial) / 6.0, 0.01, 1.0))


def run_kiss_icp(
    scans: Iterable[LidarScan],
    config: PipeslamConfig,
    *,
    voxel_m: float | None = None,
    min_motion_m: float = 0.002,
    T_map_base0: NDArray | None = None,
) -> RunProducts:
    """KISS-ICP odometry over ``scans``; one pose per scan at its stamp ``t_ns``.

    ``T_map_base0`` (4, 4) is the first base pose in the map frame (identity,
    i.e. a level start, unless the caller knows the first roll and pitch).
    The map holds each scan's deskewed points, voxelised to half the KISS voxel.
    Raises :class:`InputError` when no scan holds a point.
    """
    start = time.perf_counter()
    T_bl = config.lidar.extrinsic.T_base_sensor
    T_lb = invert(T_bl)
    T0 = np.eye(4) if T_map_base0 is None else np.asarray(T_map_base0, dtype=float)
    odometry: KissICP | None = None
    stamps: list[int] = []
    poses: list[NDArray] = []
    cloud = MapAccumulator(voxel_m=0.0)  # its voxel is set with the odometry's
    for scan in scans:
        keep = tag_mask(scan.tag, config.lidar.keep_tags, len(scan))
        points = np.asarray(scan.points, dtype=float)[keep]
        if len(points) == 0:
            continue
        offsets = np.asarray(scan.point_offset_ns, dtype=np.int64)[keep]
        span = max(int(offsets.max() - offsets.min()), 1)
        times = (offsets - offsets.min()) / span
        if odometry is None:
            voxel = voxel_m if voxel_m is not None else _pipe_voxel(points)
            odometry = KissICP(kiss_icp_config(config, voxel, min_motion_m=min_motion_m))
            cloud.voxel_m = 0.5 * voxel
        deskewed, _ = odometry.register_frame(points, times)
        T_map_base = T0 @ T_bl @ odometry.last_pose @ T_lb
        stamps.append(scan.t_ns)
        poses.append(T_map_base)
        cloud.add(len(poses) - 1, T0 @ T_bl @ odometry.last_pose, np.asarray(deskewed))
    if odometry is None:
        raise InputError("kiss_icp baseline: no LiDAR scan with points to register")
    points_map, index = cloud.result()
    return RunProducts(
        method="kiss_icp",
        mode="batch",
        sensor="lidar",
        trajectory=Trajectory(np.array(stamps, dtype=np.int64), np.array(poses)),
        points_map=points_map,
        point_pose_index=index,
        runtime_s=time.perf_counter() - start,
        notes=[
            f"KISS-ICP voxel {odometry.config.mapping.voxel_size:.3f} m, min_motion_th {min_motion_m} m"
        ],
    )
