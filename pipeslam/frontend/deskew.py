"""Motion compensation of LiDAR points with per-point times and the predicted motion.

Each point ``p_lidar`` measured at time ``t_i`` is mapped into the odometry
frame with the predicted base pose at that time,

    p_odom = T_odom_base(t_i) · T_base_lidar · p_lidar,

and from there into the base frame at any reference time ``t_ref`` with
``T_odom_base(t_ref)⁻¹``.  The caller's ``poses_at(t_ns) -> (K, 4, 4)``
(encoder + IMU dead reckoning) is sampled at ``knots`` times ``t_k`` spread
over the frame.  With the motion since the first knot
``D_k = T_0⁻¹ T_k = (Exp(θ_k), u_k)``, a point's pose is
``T(t) = T_0 · (Exp(θ(t)), u(t))`` with ``θ(t)``, ``u(t)`` interpolated
linearly between the knots (exact for a constant body rate; for a frame of
0.1 s a change of rate or axis within it costs far below a micrometre), and
``Exp(θ) p = p + a θ×p + b θ×(θ×p)``, ``a = sin|θ|/|θ|``,
``b = (1 − cos|θ|)/|θ|²`` (Rodrigues): a few passes over the points and
scalar interpolations, no per-point 3×3 matrix (a third of the former
per-knot-interval interpolation's cost; both agree to 1e-10 m).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from pipeslam.errors import InputError
from pipeslam.frontend.lidar_points import rotation_vectors, transform
from pipeslam.geometry import invert

__all__ = ["PosesAt", "deskew_to_base", "deskew_to_odom", "reference_covariance", "sample_poses"]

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
    points_base = transform(T_base_lidar, points_lidar)
    t0, t1 = int(t.min()), int(t.max())
    if t1 == t0:
        return transform(sample_poses(poses_at, np.array([t0]))[0], points_base)
    knot_t = np.linspace(t0, t1, knots).round().astype(np.int64)
    T_k = sample_poses(poses_at, knot_t)
    D = invert(T_k[0]) @ T_k
    motion = np.hstack([rotation_vectors(D[:, :3, :3]), D[:, :3, 3]])  # (K, 6): θ_k, u_k
    position = (t - t0) * ((knots - 1) / (t1 - t0))  # knots are evenly spaced
    seg = np.minimum(position.astype(np.int64), knots - 2)
    alpha = position - seg
    rows, step = np.ascontiguousarray(motion.T), np.ascontiguousarray(np.diff(motion, axis=0).T)
    at = rows[:, seg] + alpha * step[:, seg]  # (6, N): θ(t), u(t), as rows
    moved = _rotate(at[:3], np.ascontiguousarray(points_base.T)) + at[3:]
    return transform(T_k[0], moved.T)


def _rotate(t: FloatArray, q: FloatArray) -> FloatArray:
    """``Exp(θ_i) p_i`` for rotation vectors and points given as rows (3, N), by Rodrigues' formula.

    ``a = sin|θ|/|θ|`` and ``b = (1 − cos|θ|)/|θ|² = ½ (sin(|θ|/2)/(|θ|/2))²``
    through ``np.sinc`` (exact at ``θ = 0``); rows (3, N) keep every pass contiguous.
    """
    angle = np.sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2])
    a = np.sinc(angle / np.pi)
    b = 0.5 * np.sinc(angle / (2.0 * np.pi)) ** 2
    c = np.array([t[1] * q[2] - t[2] * q[1], t[2] * q[0] - t[0] * q[2], t[0] * q[1] - t[1] * q[0]])
    cc = np.array([t[1] * c[2] - t[2] * c[1], t[2] * c[0] - t[0] * c[2], t[0] * c[1] - t[1] * c[0]])
    return q + a * c + b * cc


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
    return transform(invert(T_ref), p_odom)


def reference_covariance(
    window_m: float,
    *,
    rotation_sigma_rad_per_m: float,
    rotation_floor_rad: float,
    along_sigma_rel: float,
    across_sigma_rel: float,
    floor_m: float,
) -> FloatArray:
    """Covariance (6, 6) of a keyframe's reference pose against its deskewed cloud, ``[rx ry rz tx ty tz]``.

    A keyframe's frames are placed in the odometry frame with the predicted
    poses ``T̂(t_j)`` and expressed in the base frame of the predicted pose at
    the keyframe time, ``p = T̂(t_k)⁻¹ T̂(t_j) p_j``.  With the prediction's
    error ``T̂(t) = T(t) · Exp(η(t))`` the cloud is, to first order, the true
    one moved by ``η(t_k) − η̄`` (``η̄`` the points' mean error over the
    window), and a registration of that cloud recovers the *predicted*
    reference frame: the error ``η(t_k) − η̄`` passes into the registered pose
    whole, however many points it has.  It is modelled with the dead
    reckoning's own step model (σ = rate · Δ + floor, base x along the
    track): ``Δ = window_m`` the points' mean travel between their frame and
    the keyframe time; the floor holds the error of one pose (an IMU
    orientation sample's noise, the vibration the encoder does not see).
    """
    rotation = rotation_sigma_rad_per_m * window_m + rotation_floor_rad
    along = along_sigma_rel * window_m + floor_m
    across = across_sigma_rel * window_m + floor_m
    return np.diag([rotation**2] * 3 + [along**2, across**2, across**2])
