"""Motion compensation of LiDAR points with per-point times and the predicted motion.

Each point ``p_lidar`` measured at time ``t_i`` is mapped into the odometry
frame with the predicted base pose at that time,

    p_odom = T_odom_base(t_i) · T_base_lidar · p_lidar,

and from there into the base frame at any reference time ``t_ref`` with
``T_odom_base(t_ref)⁻¹``.  The caller's ``poses_at(t_ns) -> (K, 4, 4)``
(encoder + IMU dead reckoning) is sampled at ``knots`` times spread over the
frame; between knots ``j`` and ``j+1`` the pose is interpolated on the
increment ``ΔT_j = T_j⁻¹ T_{j+1} = (R_Δ, t_Δ)`` as
``T(α) = T_j · (Exp(α · Log R_Δ), α · t_Δ)``, ``α ∈ [0, 1]`` (exact for
constant body rates within a knot interval, millimetre-small otherwise).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from pipeslam.errors import InputError
from pipeslam.geometry import invert, so3_exp, so3_log, transform_points

__all__ = ["PosesAt", "deskew_to_base", "deskew_to_odom", "sample_poses"]

FloatArray = NDArray[np.float64]
PosesAt = Callable[[NDArray[np.int64]], NDArray[np.float64]]


def sample_poses(poses_at: PosesAt, t_ns: NDArray[np.int64]) -> FloatArray:
    """Call ``poses_at`` and check that it returned one 4×4 pose per time."""
    t_ns = np.asarray(t_ns, dtype=np.int64)
    poses = np.asarray(poses_at(t_ns), dtype=float)
    if poses.shape != (len(t_ns), 4, 4):
        raise InputError(
            f"poses_at: expected shape ({len(t_ns)}, 4, 4) for {len(t_ns)} times, got {poses.shape}"
        )
    return poses


def deskew_to_odom(
    points_lidar: FloatArray,
    point_t_ns: NDArray[np.int64],
    poses_at: PosesAt,
    T_base_lidar: FloatArray,
    *,
    knots: int = 16,
) -> FloatArray:
    """Points (N, 3) of one frame from the LiDAR frame into the odometry frame at their own times.

    Parameters
    ----------
    points_lidar : (N, 3) points in the LiDAR frame, metres.
    point_t_ns : (N,) absolute point times, int64 nanoseconds.
    poses_at : predicted ``T_odom_base`` at given times, ``(K,) -> (K, 4, 4)``.
    T_base_lidar : (4, 4) LiDAR extrinsic.
    knots : number of predicted poses sampled uniformly over the frame's time span.
    """
    points_lidar = np.asarray(points_lidar, dtype=float)
    t = np.asarray(point_t_ns, dtype=np.int64)
    if t.shape != (len(points_lidar),):
        raise InputError(f"point_t_ns: expected shape ({len(points_lidar)},), got {t.shape}")
    if len(t) == 0:
        return np.zeros((0, 3))
    points_base = transform_points(T_base_lidar, points_lidar)
    t0, t1 = int(t.min()), int(t.max())
    if t1 == t0:
        return transform_points(sample_poses(poses_at, np.array([t0]))[0], points_base)
    knot_t = np.linspace(t0, t1, knots).round().astype(np.int64)
    T_k = sample_poses(poses_at, knot_t)
    delta = invert(T_k[:-1]) @ T_k[1:]
    omega = so3_log(delta[:, :3, :3])  # (K-1, 3)
    seg = np.clip(np.searchsorted(knot_t, t, side="right") - 1, 0, knots - 2)
    alpha = (t - knot_t[seg]) / np.maximum(knot_t[seg + 1] - knot_t[seg], 1)
    R_a = so3_exp(alpha[:, None] * omega[seg])  # (N, 3, 3)
    p_seg = np.einsum("nij,nj->ni", R_a, points_base) + alpha[:, None] * delta[seg, :3, 3]
    return np.einsum("nij,nj->ni", T_k[seg, :3, :3], p_seg) + T_k[seg, :3, 3]


def deskew_to_base(
    points_lidar: FloatArray,
    point_t_ns: NDArray[np.int64],
    poses_at: PosesAt,
    T_base_lidar: FloatArray,
    t_ref_ns: int,
    *,
    knots: int = 16,
) -> FloatArray:
    """Points (N, 3) in the base frame at ``t_ref_ns``: ``T_odom_base(t_ref)⁻¹ · p_odom``."""
    p_odom = deskew_to_odom(points_lidar, point_t_ns, poses_at, T_base_lidar, knots=knots)
    T_ref = sample_poses(poses_at, np.array([t_ref_ns], dtype=np.int64))[0]
    return transform_points(invert(T_ref), p_odom)
