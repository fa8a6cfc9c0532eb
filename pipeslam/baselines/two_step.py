"""The LiDAR reconstruction paper's two-step registration, as written.

Pass 1: point-to-plane ICP between consecutive scans (scan ``k`` onto scan
``k−1``, both preprocessed as the paper did: tags, range gate, statistical
outliers, voxels; no deskew), seeded with the identity and gated at the
larger threshold ``thresholds_m[0]``, giving ``T¹_{k−1,k}``; chaining them
local-to-global gives ``T_0k = T_0,k−1 · T_{k−1,k}``.

Pass 2: the difference to the encoder-provided transform,
``D_k = (T¹_{k−1,k})⁻¹ · T^enc_{k−1,k}``, is applied to the pass-1 result to
form the new initial transform ``T¹_{k−1,k} · D_k`` (which is the encoder's
relative motion itself), and the ICP is run again from there with the lower
threshold ``thresholds_m[1]``; the pass-2 transforms are chained
local-to-global into the trajectory.  ``T^enc_{k−1,k} = P(t_{k−1})⁻¹ P(t_k)``
with ``P = poses_at`` (the caller's encoder + IMU prediction of ``T_odom_base``).

Scans are registered in the base frame (the extrinsic applied first), so
the chained transforms are base poses; the first is levelled into the map
frame (:func:`pipeslam.baselines.common.level_first_pose`).

Laser-ring missions: the frames are stacked ``frames_per_scan`` at a time
into encoder-placed scans in the ring frame
(:mod:`pipeslam.baselines.ring_scans`); of the paper's preprocessing only
the statistical outlier removal (``frontend.lidar.sor_*``) and the voxels
apply (tags and the LiDAR range gate do not), then the same two passes run.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Iterable

import numpy as np
from numpy.typing import NDArray

from pipeslam.baselines.common import MapAccumulator, level_first_pose, scan_source
from pipeslam.baselines.ring_scans import DEFAULT_FRAMES_PER_SCAN
from pipeslam.config import PipeslamConfig
from pipeslam.errors import EstimationError, InputError
from pipeslam.frontend.deskew import PosesAt, sample_poses
from pipeslam.frontend.lidar_preprocess import (
    preprocess_scan,
    statistical_outlier_mask,
    voxel_downsample,
)
from pipeslam.frontend.registration import register
from pipeslam.geometry import invert, transform_points
from pipeslam.products import RunProducts
from pipeslam.types import LidarScan, RingFrame, Trajectory

__all__ = ["run_two_step"]

log = logging.getLogger(__name__)


def _icp(
    source: NDArray, target: NDArray, T_init: NDArray, threshold_m: float, config: PipeslamConfig
) -> NDArray:
    cfg = config.frontend.lidar
    try:
        return register(
            source,
            target,
            T_init,
            max_correspondence_m=threshold_m,
            robust_kernel_m=threshold_m,
            max_iterations=cfg.max_iterations,
            normal_radius_m=cfg.normal_radius_m,
            # the paper uses the pose only; small patches keep pipeslam's information
            # estimate (not used here) from refusing a small pipe's few patches
            patch_m=0.25 * cfg.normal_radius_m,
        ).T_target_source
    except EstimationError as err:
        log.warning("two_step baseline: ICP failed (%s); keeping its initial transform", err)
        return np.asarray(T_init, dtype=float)


def _clean_points(scan: LidarScan, sensor: str, config: PipeslamConfig) -> NDArray:
    """The paper's preprocessing of one scan, in the sensor frame (module docstring)."""
    if sensor == "lidar":
        return preprocess_scan(scan, config).points_lidar
    points = np.asarray(scan.points, dtype=float)
    fc = config.frontend.lidar
    if fc.sor_enabled:
        points = points[statistical_outlier_mask(points, fc.sor_neighbors, fc.sor_std_ratio)]
    return points


def run_two_step(
    scans: Iterable[LidarScan | RingFrame],
    poses_at: PosesAt,
    config: PipeslamConfig,
    *,
    thresholds_m: tuple[float, float] = (0.10, 0.03),
    voxel_m: float | None = None,
    frames_per_scan: int = DEFAULT_FRAMES_PER_SCAN,
) -> RunProducts:
    """Two-pass scan-to-scan ICP (see the module docstring); one pose per usable (stacked) scan.

    ``scans`` are LiDAR scans (LiDAR frame) or ring frames (stacked
    ``frames_per_scan`` at a time); ``poses_at`` the encoder + IMU
    ``T_odom_base`` at given times; ``thresholds_m`` the correspondence gates
    of pass 1 and pass 2 (the second must be the lower); ``voxel_m`` the scan
    voxel (default ``config.frontend.lidar.voxel_m``).  Raises
    :class:`InputError` when fewer than two scans hold points.
    """
    if not thresholds_m[1] < thresholds_m[0]:
        raise InputError(
            f"two_step thresholds_m: the second pass must be lower, got {list(thresholds_m)}"
        )
    start = time.perf_counter()
    source = scan_source(scans, config, poses_at, frames_per_scan=frames_per_scan)
    voxel = config.frontend.lidar.voxel_m if voxel_m is None else voxel_m
    stamps: list[int] = []
    clouds: list[NDArray] = []
    for scan in source.scans:
        points = _clean_points(scan, source.sensor, config)
        if len(points) >= 7:
            stamps.append(scan.t_ns)
            clouds.append(voxel_downsample(transform_points(source.T_base_sensor, points), voxel))
    if len(clouds) < 2:
        raise InputError(
            f"two_step baseline: {len(clouds)} usable {source.sensor} scans, need at least 2"
        )
    t_ns = np.array(stamps, dtype=np.int64)
    predicted = sample_poses(poses_at, t_ns)
    T_map = [level_first_pose(predicted[0])]
    cloud = MapAccumulator(voxel)
    cloud.add(0, T_map[0], clouds[0])
    for k in range(1, len(clouds)):
        T_enc = invert(predicted[k - 1]) @ predicted[k]
        T_pass1 = _icp(clouds[k], clouds[k - 1], np.eye(4), thresholds_m[0], config)
        difference = invert(T_pass1) @ T_enc
        T_pass2 = _icp(clouds[k], clouds[k - 1], T_pass1 @ difference, thresholds_m[1], config)
        T_map.append(T_map[-1] @ T_pass2)
        cloud.add(k, T_map[-1], clouds[k])
    points_map, index = cloud.result()
    return RunProducts(
        method="two_step",
        mode="batch",
        sensor=source.sensor,
        trajectory=Trajectory(t_ns, np.array(T_map)),
        points_map=points_map,
        point_pose_index=index,
        runtime_s=time.perf_counter() - start,
        notes=[
            f"two-step ICP thresholds {list(thresholds_m)} m, voxel {voxel} m"
            + (f", {frames_per_scan} ring frames per scan" if source.sensor == "ring" else "")
        ],
    )
