"""Encoder + IMU dead reckoning, the thesis's odometry: v_m = Δo · R_map_base · e_x.

The base orientation comes from the IMU (its orientation output where the
driver gives one, otherwise the integrated gyro started from the
accelerometer's gravity direction), moved into the base frame through the
extrinsic: ``R_world_base = R_world_imu · R_imu_base``.  The map frame is the
world frame turned about z so that the first pose has yaw 0, with its origin
at the first pose (docs/architecture.md).  Between two encoder samples the
base moves ``Δd`` along its x axis at the orientation of the interval's
middle:

    p_k = p_{k-1} + (d_k − d_{k-1}) · R_map_base(½(t_{k-1} + t_k)) · e_x

Streaming: encoder samples are integrated once the IMU has reached their
time, so :meth:`DeadReckoning.poses_at` answers for any time up to
:attr:`DeadReckoning.ready_until_ns`.
"""

from __future__ import annotations

import logging
from collections import deque

import numpy as np
from numpy.typing import NDArray

from pipeslam.errors import EstimationError
from pipeslam.estimation.buffers import GrowingArray
from pipeslam.geometry import (
    make_transform,
    matrix_from_quaternion,
    quaternion_from_matrix,
    so3_exp,
)
from pipeslam.types import EncoderSample, ImuSample, Trajectory

__all__ = ["DeadReckoning", "gravity_aligned_rotation", "nlerp_quaternions"]

log = logging.getLogger(__name__)


def gravity_aligned_rotation(specific_force: NDArray[np.float64]) -> NDArray[np.float64]:
    """``R_world_sensor`` with yaw 0 whose z axis is the measured "up" (accelerometer at rest)."""
    up = np.asarray(specific_force, dtype=float)
    norm = np.linalg.norm(up)
    if not np.isfinite(norm) or norm < 1e-6:
        raise EstimationError("accelerometer reads zero: cannot find the gravity direction")
    up = up / norm
    roll = np.arctan2(up[1], up[2])
    pitch = np.arctan2(-up[0], np.hypot(up[1], up[2]))
    cr, sr, cp, sp = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch)
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return Ry @ Rx


def nlerp_quaternions(q0: NDArray, q1: NDArray, w: NDArray) -> NDArray:
    """Normalised linear interpolation of unit quaternions (N, 4), weights (N,) in [0, 1].

    Accurate to < 1e-4 rad for the small angles between consecutive IMU samples.
    """
    q1 = np.where(np.sum(q0 * q1, axis=1, keepdims=True) < 0, -q1, q1)
    q = (1.0 - w)[:, None] * q0 + w[:, None] * q1
    return q / np.linalg.norm(q, axis=1, keepdims=True)


class DeadReckoning:
    """Streaming encoder + IMU dead reckoning in the map frame.

    Parameters
    ----------
    T_base_imu : (4, 4)
        The IMU's pose in the base frame (``imu.extrinsic``).
    """

    def __init__(self, T_base_imu: NDArray[np.float64]):
        self._R_imu_base = np.asarray(T_base_imu, dtype=float)[:3, :3].T
        self._imu_t = GrowingArray((), np.int64)
        self._imu_q_world_base = GrowingArray((4,))
        self._gyro_R: NDArray[np.float64] | None = None  # integrated R_world_base when no orientation
        self._last_gyro: tuple[int, NDArray[np.float64]] | None = None
        self._pending: deque[EncoderSample] = deque()
        self._enc_t = GrowingArray((), np.int64)
        self._enc_d = GrowingArray(())
        self._pos = GrowingArray((3,))
        self._R_map_world: NDArray[np.float64] | None = None
        self._imu_done = False
        self.skipped_encoder = 0

    # --- input -------------------------------------------------------------
    def add_imu(self, sample: ImuSample) -> None:
        """Take one IMU sample (orientation preferred, gyro + accelerometer otherwise)."""
        if len(self._imu_t) and sample.t_ns <= self._imu_t.view[-1]:
            return
        if sample.orientation_xyzw is not None:
            R_world_base = matrix_from_quaternion(sample.orientation_xyzw) @ self._R_imu_base
        elif sample.angular_velocity is not None:
            R_world_base = self._integrate_gyro(sample)
            if R_world_base is None:
                return
        else:
            return
        self._imu_t.append(sample.t_ns)
        self._imu_q_world_base.append(quaternion_from_matrix(R_world_base))
        self._drain()

    def add_encoder(self, sample: EncoderSample) -> None:
        """Take one encoder sample (cumulative distance)."""
        self._pending.append(sample)
        self._drain()

    def finish_imu(self) -> None:
        """No more IMU data will come: integrate what is pending with the last orientation."""
        self._imu_done = True
        self._drain()

    def _integrate_gyro(self, sample: ImuSample) -> NDArray[np.float64] | None:
        omega_base = self._R_imu_base.T @ np.asarray(sample.angular_velocity, dtype=float)
        if self._gyro_R is None:
            if sample.linear_acceleration is None:
                return None
            f_base = self._R_imu_base.T @ np.asarray(sample.linear_acceleration, dtype=float)
            self._gyro_R = gravity_aligned_rotation(f_base)
        elif self._last_gyro is not None:
            t_prev, w_prev = self._last_gyro
            dt = (sample.t_ns - t_prev) * 1e-9
            self._gyro_R = self._gyro_R @ so3_exp(0.5 * (w_prev + omega_base) * dt)
        self._last_gyro = (sample.t_ns, omega_base)
        return self._gyro_R

    # --- integration --------------------------------------------------------
    def _drain(self) -> None:
        while self._pending:
            sample = self._pending[0]
            if not self._imu_done and (not len(self._imu_t) or self._imu_t.view[-1] < sample.t_ns):
                return
            self._pending.popleft()
            self._integrate(sample)

    def _integrate(self, sample: EncoderSample) -> None:
        if len(self._enc_t) and sample.t_ns <= self._enc_t.view[-1]:
            self.skipped_encoder += 1
            return
        if self._R_map_world is None:
            R_world_base = self._orientation_world(np.array([sample.t_ns]))[0]
            yaw0 = np.arctan2(R_world_base[1, 0], R_world_base[0, 0])
            c, s = np.cos(-yaw0), np.sin(-yaw0)
            self._R_map_world = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
            position = np.zeros(3)
        else:
            t_prev = int(self._enc_t.view[-1])
            t_mid = np.array([(t_prev + sample.t_ns) // 2])
            x_axis = self._orientation_map(t_mid)[0][:, 0]
            position = self._pos.view[-1] + (sample.distance_m - self._enc_d.view[-1]) * x_axis
        self._enc_t.append(sample.t_ns)
        self._enc_d.append(sample.distance_m)
        self._pos.append(position)

    # --- queries ------------------------------------------------------------
    @property
    def ready_until_ns(self) -> int | None:
        """The latest time :meth:`poses_at` can answer without extrapolating."""
        return int(self._enc_t.view[-1]) if len(self._enc_t) else None

    def _orientation_world(self, t_ns: NDArray[np.int64]) -> NDArray[np.float64]:
        times = self._imu_t.view
        quats = self._imu_q_world_base.view
        if not len(times):
            return np.broadcast_to(np.eye(3), (len(t_ns), 3, 3)).copy()
        i1 = np.clip(np.searchsorted(times, t_ns), 1, max(len(times) - 1, 1))
        i0 = i1 - 1
        if len(times) == 1:
            return matrix_from_quaternion(np.repeat(quats, len(t_ns), axis=0)).reshape(-1, 3, 3)
        span = (times[i1] - times[i0]).astype(float)
        w = np.clip((t_ns - times[i0]) / np.where(span > 0, span, 1.0), 0.0, 1.0)
        return matrix_from_quaternion(nlerp_quaternions(quats[i0], quats[i1], w)).reshape(-1, 3, 3)

    def _orientation_map(self, t_ns: NDArray[np.int64]) -> NDArray[np.float64]:
        assert self._R_map_world is not None  # set by the first encoder sample
        return self._R_map_world @ self._orientation_world(t_ns)

    def poses_at(self, t_ns: NDArray[np.int64]) -> NDArray[np.float64]:
        """``T_map_base`` (K, 4, 4) at the given times.

        Positions are interpolated linearly between encoder samples (held
        constant outside them); orientations come from the IMU at each time.
        """
        t_ns = np.atleast_1d(np.asarray(t_ns, dtype=np.int64))
        if not len(self._enc_t):
            raise EstimationError("dead reckoning has no encoder sample yet")
        times = self._enc_t.view
        pos = self._pos.view
        positions = np.column_stack([np.interp(t_ns, times, pos[:, i]) for i in range(3)])
        return make_transform(self._orientation_map(t_ns), positions)

    def distance_at(self, t_ns: NDArray[np.int64]) -> NDArray[np.float64]:
        """Encoder distance (m, cumulative as the encoder reports it) at the given times."""
        if not len(self._enc_t):
            raise EstimationError("dead reckoning has no encoder sample yet")
        return np.interp(np.atleast_1d(t_ns), self._enc_t.view, self._enc_d.view)

    def up_in_base(self, t_ns: int) -> NDArray[np.float64] | None:
        """Gravity's "up" in the base frame at ``t_ns`` from the IMU, or None without IMU."""
        if not len(self._imu_t):
            return None
        return self._orientation_world(np.array([t_ns]))[0].T @ np.array([0.0, 0.0, 1.0])

    @property
    def has_imu(self) -> bool:
        return len(self._imu_t) > 0

    def trajectory(self) -> Trajectory:
        """The dead-reckoned poses at every integrated encoder sample."""
        self.finish_imu()
        t = self._enc_t.view.copy()
        if not len(t):
            raise EstimationError("no encoder sample could be integrated")
        return Trajectory(t_ns=t, T_map_base=self.poses_at(t))
