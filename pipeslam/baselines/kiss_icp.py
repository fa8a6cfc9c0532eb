"""KISS-ICP odometry alone, as a user would run it, set up for a pipe.

KISS-ICP 1.3.0's defaults are tuned for cars: a voxel of ``max_range/100``
(8 cm at 8 m, a quarter of a small pipe's radius) and an adaptive threshold
that only learns from frames that moved more than ``min_motion_th = 0.1 m``,
while a pipe robot moves millimetres to centimetres per scan, so the
threshold would stay at its 2 m initial value for the whole mission.  Here:

* ``mapping.voxel_size`` from the pipe's size seen in the first scan:
  ``median(√(y² + z²)) / 6`` of its points in the sensor frame (≈ R/6 when the
  sensor looks along the pipe; clipped to [2 mm, 1 m]), unless ``voxel_m`` is given;
* ``adaptive_threshold.initial_threshold = 2 · voxel`` and
  ``min_motion_th = min_motion_m`` (default 2 mm, below a pipe robot's
  per-scan step), so the threshold adapts to the real motion;
* LiDAR scans: ``data.min_range``/``max_range`` from ``config.lidar``, deskew
  on (KISS-ICP's own constant-velocity model, per-point times normalised to
  [0, 1] per frame), Livox low-confidence tags dropped
  (``config.lidar.keep_tags``), as any user would;
* laser-ring missions: the frames stacked into scans placed by the encoder
  (:mod:`pipeslam.baselines.ring_scans`, ``frames_per_scan`` frames each),
  so deskew off and ``min_range = 0``; ``max_range = 20 · median(√(y² + z²))``
  (≈ 10 pipe diameters: KISS-ICP keeps map voxels within ``max_range`` of the
  sensor, and scales its rotation error by it).

The sensor trajectory (KISS-ICP's frame = the first sensor pose) is turned
into base poses with the extrinsic (LiDAR or ring):
``T_map_base,k = T_map_base,0 · T_base_sensor · T_s0_sk · T_base_sensor⁻¹``.
"""

from __future__ import annotations

import time
from collections.abc import Iterable

import numpy as np
from kiss_icp.config import KISSConfig
from kiss_icp.kiss_icp import KissICP
from numpy.typing import NDArray

from pipeslam.baselines.common import MapAccumulator, scan_source
from pipeslam.baselines.ring_scans import DEFAULT_FRAMES_PER_SCAN
from pipeslam.config import PipeslamConfig
from pipeslam.errors import InputError
from pipeslam.frontend.deskew import PosesAt
from pipeslam.frontend.lidar_preprocess import tag_mask
from pipeslam.geometry import invert
from pipeslam.products import RunProducts
from pipeslam.types import LidarScan, RingFrame, Trajectory

__all__ = ["kiss_icp_config", "run_kiss_icp"]

#: the ring's KISS-ICP max_range in pipe radii (module docstring)
RING_RANGE_RADII = 20.0


def kiss_icp_config(
    config: PipeslamConfig,
    voxel_m: float,
    *,
    min_motion_m: float = 0.002,
    ring_radius_m: float | None = None,
) -> KISSConfig:
    """The KISS-ICP configuration used for pipes (see the module docstring).

    ``ring_radius_m`` (the pipe radius seen in the first stacked ring scan)
    selects the ring settings; without it, the LiDAR ones.
    """
    kiss = KISSConfig()
    if ring_radius_m is None:
        kiss.data.min_range = config.lidar.min_range_m
        kiss.data.max_range = config.lidar.max_range_m
        kiss.data.deskew = True
    else:
        kiss.data.min_range = 0.0
        kiss.data.max_range = RING_RANGE_RADII * ring_radius_m
        kiss.data.deskew = False
    kiss.mapping.voxel_size = voxel_m
    kiss.adaptive_threshold.initial_threshold = 2.0 * voxel_m
    kiss.adaptive_threshold.min_motion_th = min_motion_m
    return kiss


def _radial_median(points_sensor: NDArray) -> float:
    return float(np.median(np.hypot(points_sensor[:, 1], points_sensor[:, 2])))


def run_kiss_icp(
    scans: Iterable[LidarScan | RingFrame],
    config: PipeslamConfig,
    *,
    voxel_m: float | None = None,
    min_motion_m: float = 0.002,
    T_map_base0: NDArray | None = None,
    poses_at: PosesAt | None = None,
    frames_per_scan: int = DEFAULT_FRAMES_PER_SCAN,
) -> RunProducts:
    """KISS-ICP odometry over LiDAR scans or ring frames; one pose per (stacked) scan at its stamp.

    Parameters
    ----------
    scans : LiDAR scans (LiDAR frame) or ring frames, in time order.
    config : the run's config (extrinsics, ``lidar`` gates and tags, ``ring`` calibration).
    voxel_m : KISS-ICP voxel; default from the first scan (module docstring).
    min_motion_m : KISS-ICP ``adaptive_threshold.min_motion_th``.
    T_map_base0 : (4, 4) the first base pose in the map frame (identity, i.e. a
        level start, unless the caller knows the first roll and pitch).
    poses_at : encoder + IMU ``T_odom_base`` at given times; needed for ring
        frames only, to stack ``frames_per_scan`` of them into a scan
        (:mod:`pipeslam.baselines.ring_scans`).

    The map holds each scan's (deskewed) points, voxelised to half the KISS voxel.
    Raises :class:`InputError` when no scan holds a point.
    """
    start = time.perf_counter()
    source = scan_source(scans, config, poses_at, frames_per_scan=frames_per_scan)
    T_bs = source.T_base_sensor
    T_sb = invert(T_bs)
    T0 = np.eye(4) if T_map_base0 is None else np.asarray(T_map_base0, dtype=float)
    odometry: KissICP | None = None
    stamps: list[int] = []
    poses: list[NDArray] = []
    cloud = MapAccumulator(voxel_m=0.0)  # its voxel is set with the odometry's
    for scan in source.scans:
        keep = tag_mask(scan.tag, config.lidar.keep_tags, len(scan))
        points = np.asarray(scan.points, dtype=float)[keep]
        if len(points) == 0:
            continue
        offsets = np.asarray(scan.point_offset_ns, dtype=np.int64)[keep]
        span = max(int(offsets.max() - offsets.min()), 1)
        times = (offsets - offsets.min()) / span
        if odometry is None:
            radius = _radial_median(points)
            voxel = voxel_m if voxel_m is not None else float(np.clip(radius / 6.0, 0.002, 1.0))
            ring_radius = radius if source.sensor == "ring" else None
            odometry = KissICP(
                kiss_icp_config(config, voxel, min_motion_m=min_motion_m, ring_radius_m=ring_radius)
            )
            cloud.voxel_m = 0.5 * voxel
        deskewed, _ = odometry.register_frame(points, times)
        stamps.append(scan.t_ns)
        poses.append(T0 @ T_bs @ odometry.last_pose @ T_sb)
        cloud.add(len(poses) - 1, T0 @ T_bs @ odometry.last_pose, np.asarray(deskewed))
    if odometry is None:
        raise InputError("kiss_icp baseline: no LiDAR scan or ring frame with points to register")
    points_map, index = cloud.result()
    kiss = odometry.config
    return RunProducts(
        method="kiss_icp",
        mode="batch",
        sensor=source.sensor,
        trajectory=Trajectory(np.array(stamps, dtype=np.int64), np.array(poses)),
        points_map=points_map,
        point_pose_index=index,
        runtime_s=time.perf_counter() - start,
        notes=[
            f"KISS-ICP voxel {kiss.mapping.voxel_size:.3f} m, min_motion_th {min_motion_m} m, "
            f"range [{kiss.data.min_range:g}, {kiss.data.max_range:.3g}] m, deskew {kiss.data.deskew}"
            + (f", {frames_per_scan} ring frames per scan" if source.sensor == "ring" else "")
        ],
    )
