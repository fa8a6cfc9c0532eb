"""Laser-ring frames as point-cloud "scans", as a user would feed them to a LiDAR odometry.

One ring frame is a planar curve: ICP cannot register it on its own.  A user
with a ring rig who wants KISS-ICP (or the LiDAR paper's ICP) would
triangulate each frame and stack a few consecutive frames into one cloud,
placing them with the wheel encoder (+ IMU).  That is what this module does:

1. each frame goes through the ring front end's public API,
   ``RingFrontend(config).process(frame)`` (centre correction, triangulation,
   sentinel/NaN handling); frames it skips (no laser, too few points) are
   left out; the kept points are ``RingMeasurement.points_ring`` — every
   valid triangulated point, reflections included, as a user's own
   triangulation would give them (the ICPs' robust kernels face them);
2. consecutive processed frames are grouped ``frames_per_scan`` at a time,
   a new group every ``stride`` frames (default half a group: consecutive
   scans share half their frames, as consecutive LiDAR scans share most of
   their view — with disjoint stacks a scan-to-scan ICP would have no common
   surface); a last, shorter step closes the mission;
3. every frame ``j`` of a group is placed in the ring frame of the group's
   **last** frame ``r`` with the caller's encoder + IMU prediction
   ``P(t) = T_odom_base(t)``:
   ``T_ring_r_ring_j = T_base_ring⁻¹ · P(t_r)⁻¹ · P(t_j) · T_base_ring``;
4. the group becomes one :class:`~pipeslam.types.LidarScan` stamped ``t_r``,
   points in the ring frame at ``t_r``, ``point_offset_ns = t_j − t_r`` (≤ 0),
   no tags.  The points are already motion-compensated by the encoder, so
   the baselines do not deskew them again.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable, Iterator

import numpy as np
from numpy.typing import NDArray

from pipeslam.config import PipeslamConfig
from pipeslam.errors import ConfigError
from pipeslam.frontend.deskew import PosesAt, sample_poses
from pipeslam.frontend.ring import RingFrontend, RingMeasurement
from pipeslam.geometry import invert
from pipeslam.types import LidarScan, RingFrame

__all__ = ["DEFAULT_FRAMES_PER_SCAN", "ring_scans"]

FloatArray = NDArray[np.float64]

#: ring frames stacked into one scan (at 15 Hz, 0.67 s; a few cm of pipe at a crawler's speed)
DEFAULT_FRAMES_PER_SCAN = 10


def _stack(
    group: Iterable[RingMeasurement], poses_at: PosesAt, T_base_ring: FloatArray
) -> LidarScan:
    """One scan from a group of measurements, in the ring frame of the last one (steps 3–4)."""
    group = list(group)
    t_ns = np.array([m.t_ns for m in group], dtype=np.int64)
    P = sample_poses(poses_at, t_ns)  # (F, 4, 4) T_odom_base
    T_rr = invert(T_base_ring) @ invert(P[-1]) @ P @ T_base_ring  # (F, 4, 4) T_ring_r_ring_j
    counts = np.array([len(m.points_ring) for m in group])
    frame = np.repeat(np.arange(len(group)), counts)
    points = np.vstack([m.points_ring for m in group])
    placed = np.einsum("nij,nj->ni", T_rr[frame, :3, :3], points) + T_rr[frame, :3, 3]
    return LidarScan(
        t_ns=int(t_ns[-1]),
        points=placed,
        point_offset_ns=(t_ns - t_ns[-1])[frame],
    )


def ring_scans(
    frames: Iterable[RingFrame],
    poses_at: PosesAt,
    config: PipeslamConfig,
    *,
    frames_per_scan: int = DEFAULT_FRAMES_PER_SCAN,
    stride: int | None = None,
) -> Iterator[LidarScan]:
    """Stream ring frames as stacked point-cloud scans in the ring frame (module docstring).

    Parameters
    ----------
    frames : ring frames in time order.
    poses_at : encoder + IMU prediction ``T_odom_base`` at given times, ``(K,) -> (K, 4, 4)``.
    config : the run's config (``ring.*`` calibration and extrinsic, ``frontend.ring``).
    frames_per_scan : processed frames per scan, ≥ 1.
    stride : processed frames from one scan to the next, 1 … ``frames_per_scan``
        (default ``max(frames_per_scan // 2, 1)``).

    Raises :class:`ConfigError` for ``frames_per_scan`` or ``stride`` out of
    range, or a missing ring calibration key.
    """
    step = max(frames_per_scan // 2, 1) if stride is None else stride
    if frames_per_scan < 1 or not 1 <= step <= frames_per_scan:
        raise ConfigError(
            f"frames_per_scan {frames_per_scan}, stride {stride}: expected 1 <= stride <= frames_per_scan"
        )
    frontend = RingFrontend(config)
    T_base_ring = config.ring.extrinsic.T_base_sensor
    group: deque[RingMeasurement] = deque(maxlen=frames_per_scan)
    fresh = 0  # frames added since the last scan
    for frame in frames:
        measurement = frontend.process(frame)
        if measurement is None or len(measurement.points_ring) == 0:
            continue
        group.append(measurement)
        fresh += 1
        if len(group) == frames_per_scan and fresh >= step:
            yield _stack(group, poses_at, T_base_ring)
            fresh = 0
    if fresh:
        yield _stack(group, poses_at, T_base_ring)
