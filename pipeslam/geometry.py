"""Rigid-body helpers on 4×4 homogeneous matrices and unit quaternions.

Naming follows ``T_a_b``: the pose of frame b in frame a, so that
``p_a = T_a_b @ p_b`` and ``T_a_c = T_a_b @ T_b_c``.  Quaternions are
Hamilton, ordered ``[x, y, z, w]`` (as in ROS and TUM files).  Euler angles
are roll, pitch, yaw with ``R = Rz(yaw) · Ry(pitch) · Rx(roll)`` (URDF).
Tangent vectors of SE(3) are ordered ``[rx, ry, rz, tx, ty, tz]`` as in GTSAM.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

__all__ = [
    "invert",
    "make_transform",
    "matrix_from_quaternion",
    "matrix_from_rpy",
    "matrix_from_unit_quaternions",
    "quaternion_from_matrix",
    "quaternion_multiply",
    "rpy_from_matrix",
    "skew",
    "so3_exp",
    "so3_log",
    "transform_from_xyz_rpy_deg",
    "transform_points",
]

FloatArray = NDArray[np.float64]


def matrix_from_rpy(rpy_rad: ArrayLike) -> FloatArray:
    """Rotation matrix ``Rz(yaw) · Ry(pitch) · Rx(roll)`` from ``[roll, pitch, yaw]``.

    Accepts shape (3,) or (N, 3); returns (3, 3) or (N, 3, 3).
    """
    return Rotation.from_euler("xyz", np.asarray(rpy_rad, dtype=float)).as_matrix()


def rpy_from_matrix(R: ArrayLike) -> FloatArray:
    """Inverse of :func:`matrix_from_rpy`: ``[roll, pitch, yaw]`` in radians."""
    return Rotation.from_matrix(np.asarray(R, dtype=float)).as_euler("xyz")


def matrix_from_quaternion(q_xyzw: ArrayLike) -> FloatArray:
    """Rotation matrix from a Hamilton quaternion ``[x, y, z, w]`` ((4,) or (N, 4))."""
    return Rotation.from_quat(np.asarray(q_xyzw, dtype=float)).as_matrix()


def quaternion_from_matrix(R: ArrayLike) -> FloatArray:
    """Hamilton quaternion ``[x, y, z, w]`` with ``w >= 0`` from a rotation matrix."""
    q = Rotation.from_matrix(np.asarray(R, dtype=float)).as_quat()
    return np.where(q[..., 3:4] < 0, -q, q)


def quaternion_multiply(q1_xyzw: ArrayLike, q2_xyzw: ArrayLike) -> FloatArray:
    """Hamilton product ``q1 ⊗ q2`` of quaternions ``[x, y, z, w]`` ((4,) or (N, 4), broadcast).

    ``R(q1 ⊗ q2) = R(q1) · R(q2)``: with ``q_a_b`` and ``q_b_c`` it gives ``q_a_c``.
    """
    x1, y1, z1, w1 = np.moveaxis(np.asarray(q1_xyzw, dtype=float), -1, 0)
    x2, y2, z2, w2 = np.moveaxis(np.asarray(q2_xyzw, dtype=float), -1, 0)
    return np.stack(
        [
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        ],
        axis=-1,
    )


def matrix_from_unit_quaternions(q_xyzw: ArrayLike) -> FloatArray:
    """Rotation matrices (N, 3, 3) of unit quaternions ``[x, y, z, w]`` (N, 4), closed form.

    The quaternions are taken as normalised (no check, no division): for the
    many small batches of a streaming estimator, where
    :func:`matrix_from_quaternion`'s per-call overhead dominates.
    """
    q = np.asarray(q_xyzw, dtype=float)
    x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    x2, y2, z2, w2 = x * x, y * y, z * z, w * w
    xy, zw, xz, yw, yz, xw = x * y, z * w, x * z, y * w, y * z, x * w
    R = np.empty((q.shape[0], 3, 3))
    R[:, 0, 0] = x2 - y2 - z2 + w2
    R[:, 1, 0] = 2.0 * (xy + zw)
    R[:, 2, 0] = 2.0 * (xz - yw)
    R[:, 0, 1] = 2.0 * (xy - zw)
    R[:, 1, 1] = -x2 + y2 - z2 + w2
    R[:, 2, 1] = 2.0 * (yz + xw)
    R[:, 0, 2] = 2.0 * (xz + yw)
    R[:, 1, 2] = 2.0 * (yz - xw)
    R[:, 2, 2] = -x2 - y2 + z2 + w2
    return R


def make_transform(R: ArrayLike, t: ArrayLike) -> FloatArray:
    """4×4 transform from a rotation (3, 3) and translation (3,); batched over a leading axis."""
    R = np.asarray(R, dtype=float)
    t = np.asarray(t, dtype=float)
    T = np.zeros((*R.shape[:-2], 4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = t
    T[..., 3, 3] = 1.0
    return T


def transform_from_xyz_rpy_deg(xyz: ArrayLike, rpy_deg: ArrayLike) -> FloatArray:
    """``T_parent_child`` from URDF-style ``xyz`` (m) and ``rpy`` (degrees)."""
    return make_transform(matrix_from_rpy(np.radians(rpy_deg)), xyz)


def invert(T: ArrayLike) -> FloatArray:
    """Inverse of a rigid transform (4, 4) or a stack (N, 4, 4), without a general inverse."""
    T = np.asarray(T, dtype=float)
    R = T[..., :3, :3]
    Rt = np.swapaxes(R, -1, -2)
    t = T[..., :3, 3]
    return make_transform(Rt, -np.einsum("...ij,...j->...i", Rt, t))


def transform_points(T_a_b: ArrayLike, points_b: ArrayLike) -> FloatArray:
    """``p_a = R p_b + t`` for points (N, 3) and one transform (4, 4)."""
    T = np.asarray(T_a_b, dtype=float)
    p = np.asarray(points_b, dtype=float)
    return p @ T[:3, :3].T + T[:3, 3]


def skew(v: ArrayLike) -> FloatArray:
    """The cross-product matrix ``[v]×`` with ``[v]× w = v × w``; (3,) → (3, 3), (N, 3) → (N, 3, 3)."""
    v = np.asarray(v, dtype=float)
    S = np.zeros((*v.shape[:-1], 3, 3))
    S[..., 0, 1], S[..., 0, 2] = -v[..., 2], v[..., 1]
    S[..., 1, 0], S[..., 1, 2] = v[..., 2], -v[..., 0]
    S[..., 2, 0], S[..., 2, 1] = -v[..., 1], v[..., 0]
    return S


def so3_exp(omega: ArrayLike) -> FloatArray:
    """Rotation matrix ``exp([ω]×)`` of a rotation vector (3,) or (N, 3)."""
    return Rotation.from_rotvec(np.asarray(omega, dtype=float)).as_matrix()


def so3_log(R: ArrayLike) -> FloatArray:
    """Rotation vector ``ω`` with ``exp([ω]×) = R``; |ω| ≤ π."""
    return Rotation.from_matrix(np.asarray(R, dtype=float)).as_rotvec()
