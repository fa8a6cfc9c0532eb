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

Cost: ``add_imu`` and ``add_encoder`` only check and queue a sample (a few
Python operations); the rotation conversions, the gyro integration and the
positions are computed in one numpy pass over everything queued when a query
needs them (``poses_at``, ``up_in_base``, ``trajectory``), or every
``_CHUNK`` samples so the queue stays short.  The results are those of
integrating sample by sample: positions are the same sums in the same order,
orientations a quaternion product instead of a rotation-matrix round trip
(within 1e-15).

Memory: every accepted IMU sample keeps its time and ``q_world_base``
(40 bytes), every encoder sample its time, distance and position (40 bytes):
about 45 MB for an hour at 200 Hz IMU and 100 Hz encoder.  The whole history
is kept because the baselines (two-step, odometry map, ``trajectory``) query
every past time once the mission has been read; :class:`PipeSlam` itself only
asks for the pending scan or keyframe.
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
    matrix_from_unit_quaternions,
    quaternion_from_matrix,
    quaternion_multiply,
    so3_exp,
)
from pipeslam.types import EncoderSample, ImuSample, Trajectory

__all__ = ["DeadReckoning", "gravity_aligned_rotation", "nlerp_quaternions"]

log = logging.getLogger(__name__)

_CHUNK = 4096  # queued samples converted at once at the latest (bounds the queue's memory)

# a queued IMU sample: (t_ns, q_world_imu xyzw, ω_imu, f_imu that starts the gyro), None where absent
_Vec = NDArray[np.float64] | None
_RawImu = tuple[int, _Vec, _Vec, _Vec]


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


def _interp_near(t_ns: NDArray[np.int64], times: NDArray[np.int64], values: NDArray) -> NDArray:
    """``np.interp`` of ``values`` (N,) or (N, C) over ``times`` at ``t_ns``, held outside them.

    Only the samples from just before the earliest to just after the latest
    query take part (two binary searches), so a query costs the same an hour
    into a mission as at its start; the numbers are those of ``np.interp``
    over every sample (the same bracketing pair, converted to float alike).
    """
    if not t_ns.size:
        return np.zeros((0, *values.shape[1:]))
    if t_ns.size == 1 and values.ndim == 1 and len(times):
        return np.array([_interp_one(int(t_ns.flat[0]), times, values)])
    lo = max(int(np.searchsorted(times, t_ns.min(), side="left")) - 2, 0)
    hi = min(int(np.searchsorted(times, t_ns.max(), side="right")) + 2, len(times))
    x, v = times[lo:hi], values[lo:hi]
    if v.ndim == 1:
        return np.interp(t_ns, x, v)
    return np.column_stack([np.interp(t_ns, x, v[:, i]) for i in range(v.shape[1])])


def _interp_one(t_ns: int, times: NDArray[np.int64], values: NDArray[np.float64]) -> float:
    """``np.interp(t_ns, times, values)`` for one time, without numpy's per-call overhead.

    The same arithmetic as numpy's: ``slope·(x − x_j) + y_j`` with
    ``slope = (y_{j+1} − y_j)/(x_{j+1} − x_j)``, held at the ends, times as float64
    (whose 256 ns steps at today's epoch times can merge a time with the next sample's:
    the bracket is chosen by the float times, as numpy does).
    """
    x = float(t_ns)
    j = int(np.searchsorted(times, t_ns, side="right")) - 1
    while j + 1 < len(times) and float(times[j + 1]) <= x:
        j += 1
    if j < 0:
        return float(values[0])
    if j >= len(times) - 1:
        return float(values[-1])
    x0, x1 = float(times[j]), float(times[j + 1])
    y0, y1 = float(values[j]), float(values[j + 1])
    slope = (y1 - y0) / (x1 - x0)
    return slope * (x - x0) + y0


class DeadReckoning:
    """Streaming encoder + IMU dead reckoning in the map frame.

    Parameters
    ----------
    T_base_imu : (4, 4)
        The IMU's pose in the base frame (``imu.extrinsic``).
    """

    def __init__(self, T_base_imu: NDArray[np.float64]):
        self._R_imu_base = np.asarray(T_base_imu, dtype=float)[:3, :3].T
        self._q_imu_base = quaternion_from_matrix(self._R_imu_base)
        # IMU: accepted samples, converted (times, q_world_base) and still queued
        self._imu_t = GrowingArray((), np.int64)
        self._imu_q_world_base = GrowingArray((4,))
        self._imu_queue: list[_RawImu] = []
        self._imu_last_ns: int | None = None
        self._gyro_started = False
        # without orientation: the integrated R_world_base and the last gyro sample's (t_ns, ω_base)
        self._gyro_R: NDArray[np.float64] | None = None
        self._last_gyro: tuple[int, NDArray[np.float64]] | None = None
        # encoder: waiting for the IMU, accepted (times, distances), integrated (positions)
        self._pending: deque[EncoderSample] = deque()
        self._enc_queue: list[tuple[int, float]] = []
        self._enc_last_ns: int | None = None
        self._enc_t = GrowingArray((), np.int64)
        self._enc_d = GrowingArray(())
        self._pos = GrowingArray((3,))
        self._R_map_world: NDArray[np.float64] | None = None
        self._imu_done = False
        self.skipped_encoder = 0

    # --- input -------------------------------------------------------------
    def add_imu(self, sample: ImuSample) -> None:
        """Take one IMU sample (orientation preferred, gyro + accelerometer otherwise).

        A sample not later than the last accepted one is ignored, and so is a
        gyro-only sample before the first one with an accelerometer reading.
        """
        t_ns = sample.t_ns
        if self._imu_last_ns is not None and t_ns <= self._imu_last_ns:
            return
        if sample.orientation_xyzw is not None:
            self._imu_queue.append((t_ns, sample.orientation_xyzw, None, None))
        elif sample.angular_velocity is not None:
            start = None
            if not self._gyro_started:
                if sample.linear_acceleration is None:
                    return
                self._gyro_started = True
                start = sample.linear_acceleration
            self._imu_queue.append((t_ns, None, sample.angular_velocity, start))
        else:
            return
        self._imu_last_ns = t_ns
        if len(self._imu_queue) >= _CHUNK:
            self._convert_imu()
        self._drain()

    def add_encoder(self, sample: EncoderSample) -> None:
        """Take one encoder sample (cumulative distance)."""
        self._pending.append(sample)
        self._drain()

    def finish_imu(self) -> None:
        """No more IMU data will come: integrate what is pending with the last orientation."""
        self._imu_done = True
        self._drain()

    # --- batched conversion --------------------------------------------------
    def _convert_imu(self) -> None:
        """Queued IMU samples → ``q_world_base`` rows (orientation samples and gyro samples apart)."""
        queue, self._imu_queue = self._imu_queue, []
        if not queue:
            return
        has_q = np.array([s[1] is not None for s in queue])
        q = np.empty((len(queue), 4))
        if has_q.any():  # q_world_base = q_world_imu ⊗ q_imu_base, w >= 0
            q_world_imu = np.array([s[1] for s in queue if s[1] is not None], dtype=float)
            norm = np.linalg.norm(q_world_imu, axis=1, keepdims=True)
            bad = ~(norm[:, 0] > 1e-12)  # zero, NaN or inf
            if bad.any():
                t_bad = np.array([s[0] for s in queue if s[1] is not None])[bad][0]
                size = norm[bad][0, 0]
                raise EstimationError(
                    f"IMU orientation at {t_bad} ns is not a rotation (quaternion norm {size})"
                )
            q_world_imu /= norm
            q_world_base = quaternion_multiply(q_world_imu, self._q_imu_base)
            q[has_q] = np.where(q_world_base[:, 3:4] < 0, -q_world_base, q_world_base)
        if not has_q.all():
            gyro = [s for s in queue if s[1] is None]
            q[~has_q] = quaternion_from_matrix(self._integrate_gyro(gyro))
        self._imu_t.extend(np.array([s[0] for s in queue], dtype=np.int64))
        self._imu_q_world_base.extend(q)

    def _integrate_gyro(self, queue: list[_RawImu]) -> NDArray[np.float64]:
        """``R_world_base`` (M, 3, 3) after each gyro sample, trapezoidal in the rates.

        ``R_k = R_{k−1} · exp(½(ω_{k−1} + ω_k) Δt_k)`` with ω in the base frame (rad/s), Δt in s.

        The first sample of the mission starts from the accelerometer's gravity
        direction with yaw 0 (:func:`gravity_aligned_rotation`).
        """
        t = np.array([s[0] for s in queue], dtype=np.int64)
        # rows ω_base = R_base_imu ω_imu
        omega = np.array([s[2] for s in queue], dtype=float) @ self._R_imu_base
        out = np.empty((len(queue), 3, 3))
        first = 0
        if self._gyro_R is None:
            f_base = self._R_imu_base.T @ np.asarray(queue[0][3], dtype=float)
            self._gyro_R = gravity_aligned_rotation(f_base)
            out[0] = self._gyro_R
            first = 1
        else:
            assert self._last_gyro is not None  # set with the first gyro rotation
            t = np.concatenate([[self._last_gyro[0]], t])
            omega = np.vstack([self._last_gyro[1], omega])
        dt = np.diff(t) * 1e-9
        steps = so3_exp(0.5 * (omega[:-1] + omega[1:]) * dt[:, None]).reshape(-1, 3, 3)
        R = self._gyro_R
        for k, step in enumerate(steps, start=first):  # a running product: sequential by nature
            R = R @ step
            out[k] = R
        self._gyro_R = R
        self._last_gyro = (int(t[-1]), omega[-1])
        return out

    def _drain(self) -> None:
        """Accept the waiting encoder samples the IMU has reached (all of them once it is done)."""
        pending = self._pending
        while pending:
            sample = pending[0]
            imu_behind = self._imu_last_ns is None or self._imu_last_ns < sample.t_ns
            if imu_behind and not self._imu_done:
                return
            pending.popleft()
            if self._enc_last_ns is not None and sample.t_ns <= self._enc_last_ns:
                self.skipped_encoder += 1
                continue
            self._enc_last_ns = sample.t_ns
            self._enc_queue.append((sample.t_ns, sample.distance_m))
            if len(self._enc_queue) >= _CHUNK:
                self._convert_encoder()

    def _convert_encoder(self) -> None:
        """Queued accepted encoder samples → the time and distance arrays."""
        if self._enc_queue:
            self._enc_t.extend(np.array([s[0] for s in self._enc_queue], dtype=np.int64))
            self._enc_d.extend(np.array([s[1] for s in self._enc_queue], dtype=float))
            self._enc_queue = []

    def _integrate(self) -> None:
        """Positions of every accepted encoder sample not integrated yet, in one pass.

        ``p_k = p_{k−1} + (d_k − d_{k−1}) · R_map_base(t_mid) e_x`` with
        ``t_mid = ⌊(t_{k−1} + t_k)/2⌋``, summed in order (``cumsum``); the
        first sample is the origin and fixes ``R_map_world`` (its yaw removed).
        """
        self._convert_imu()
        self._convert_encoder()
        start, n = len(self._pos), len(self._enc_t)
        if start == n:
            return
        t, d = self._enc_t.view, self._enc_d.view
        if start == 0:
            R_world_base = self._orientation_world(t[:1])[0]
            yaw0 = np.arctan2(R_world_base[1, 0], R_world_base[0, 0])
            c, s = np.cos(-yaw0), np.sin(-yaw0)
            self._R_map_world = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
            self._pos.append(np.zeros(3))
            start = 1
            if n == 1:
                return
        t_prev = t[start - 1 : n - 1]
        t_mid = t_prev + (t[start:n] - t_prev) // 2  # = ⌊(t_prev + t)/2⌋ without int64 overflow
        x_axis = self._orientation_map(t_mid)[:, :, 0]
        steps = (d[start:n] - d[start - 1 : n - 1])[:, None] * x_axis
        self._pos.extend(np.cumsum(np.vstack([self._pos.view[-1:], steps]), axis=0)[1:])

    # --- queries ------------------------------------------------------------
    @property
    def ready_until_ns(self) -> int | None:
        """The latest time :meth:`poses_at` can answer without extrapolating."""
        return self._enc_last_ns

    def _orientation_world(self, t_ns: NDArray[np.int64]) -> NDArray[np.float64]:
        """``R_world_base`` (K, 3, 3): nlerp between the converted IMU samples around each time."""
        times = self._imu_t.view
        quats = self._imu_q_world_base.view
        if not len(times):
            return np.broadcast_to(np.eye(3), (len(t_ns), 3, 3)).copy()
        if len(times) == 1:
            return matrix_from_unit_quaternions(np.repeat(quats, len(t_ns), axis=0))
        i1 = np.minimum(np.maximum(np.searchsorted(times, t_ns), 1), len(times) - 1)
        i0 = i1 - 1
        span = (times[i1] - times[i0]).astype(float)
        w = np.minimum(np.maximum((t_ns - times[i0]) / np.where(span > 0, span, 1.0), 0.0), 1.0)
        return matrix_from_unit_quaternions(nlerp_quaternions(quats[i0], quats[i1], w))

    def _orientation_map(self, t_ns: NDArray[np.int64]) -> NDArray[np.float64]:
        assert self._R_map_world is not None  # set by the first encoder sample
        return self._R_map_world @ self._orientation_world(t_ns)

    def poses_at(self, t_ns: NDArray[np.int64]) -> NDArray[np.float64]:
        """``T_map_base`` (K, 4, 4) at the given times.

        Positions are interpolated linearly between encoder samples (held
        constant outside them); orientations come from the IMU at each time.
        """
        t_ns = np.atleast_1d(np.asarray(t_ns, dtype=np.int64))
        if self._enc_last_ns is None:
            raise EstimationError("dead reckoning has no encoder sample yet")
        self._integrate()
        times = self._enc_t.view
        pos = self._pos.view
        positions = _interp_near(t_ns, times, pos)
        return make_transform(self._orientation_map(t_ns), positions)

    def distance_at(self, t_ns: NDArray[np.int64]) -> NDArray[np.float64]:
        """Encoder distance (m, cumulative as the encoder reports it) at the given times."""
        if self._enc_last_ns is None:
            raise EstimationError("dead reckoning has no encoder sample yet")
        self._convert_encoder()
        return _interp_near(np.atleast_1d(t_ns), self._enc_t.view, self._enc_d.view)

    def up_in_base(self, t_ns: int) -> NDArray[np.float64] | None:
        """Gravity's "up" in the base frame at ``t_ns`` from the IMU, or None without IMU."""
        if self._imu_last_ns is None:
            return None
        self._convert_imu()
        return self._orientation_world(np.array([t_ns]))[0].T @ np.array([0.0, 0.0, 1.0])

    @property
    def has_imu(self) -> bool:
        return self._imu_last_ns is not None

    def trajectory(self) -> Trajectory:
        """The dead-reckoned poses at every integrated encoder sample."""
        self.finish_imu()
        if self._enc_last_ns is None:
            raise EstimationError("no encoder sample could be integrated")
        self._convert_encoder()
        t = self._enc_t.view.copy()
        return Trajectory(t_ns=t, T_map_base=self.poses_at(t))
