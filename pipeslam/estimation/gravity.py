"""A keyframe's gravity direction from the accelerometer, the base's own acceleration taken out.

The accelerometer measures the specific force ``f = R_map_imuᵀ (a + g ẑ) + b_a + n``
(m/s², IMU frame), ``a`` the IMU's acceleration in the map.  Over a keyframe's
interval ``(t_{k−1}, t_k]`` each sample is rotated into the map with the
dead reckoning's orientation ``R_i = R_map_base(t_i)`` (its drift cancels
in the relative rotations ``R_kᵀ R_i`` of one interval) and averaged; the
base's mean acceleration over the interval is the change of its
dead-reckoned velocity ``v(t) = (p(t) − p(t − h)) / h`` (encoder distance
along the IMU heading, lag ``h``), which holds the speed changes and the
turn of the velocity in a bend alike.  The measurement, in base k, over
standard gravity, is

    m = R_kᵀ (mean_i(R_i f_i^base) − (v(t_k) − v(t_{k−1})) / (t_k − t_{k−1})) / g,

``≈ R_kᵀ ẑ + b_a/g`` (:mod:`pipeslam.factors.accel`).  Its σ per component
is the samples' scatter over ``√n`` (noise and vibration), the size of the
removed acceleration (``|ā|/g``: a slip, a wheel hop or the lever arm to the
IMU makes it wrong by up to its own size) and a floor, in quadrature.

Samples are kept only until the keyframe that covers them has been
measured: memory stays bounded over any mission.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pipeslam.types import ImuSample

__all__ = ["STANDARD_GRAVITY_M_S2", "AccelGravity", "GravityMeasurement"]

STANDARD_GRAVITY_M_S2 = 9.80665
_FIRST_WINDOW_NS = 500_000_000  # the first keyframe averages the half second before it
_MIN_SAMPLES = 5
_PLAUSIBLE_NORM = (0.8, 1.2)  # |m| of a real gravity measurement, in g

PosesAt = Callable[[NDArray[np.int64]], NDArray[np.float64]]


@dataclass(frozen=True, slots=True)
class GravityMeasurement:
    """Mean specific force over g in base k (3,), its 1σ per component, and the samples averaged."""

    specific_force_over_g: NDArray[np.float64]
    sigma: float
    n_samples: int


class AccelGravity:
    """Streaming accelerometer samples → one :class:`GravityMeasurement` per keyframe.

    Parameters
    ----------
    T_base_imu : (4, 4)
        The IMU's pose in the base frame (``imu.extrinsic``).
    velocity_lag_s : float
        ``h`` of the backward-difference velocity (long enough to average the
        encoder's ticks, short against a start or a stop).
    sigma_floor : float
        Smallest σ of one measurement (dimensionless, ≈ rad of tilt).
    """

    def __init__(self, T_base_imu: NDArray[np.float64], velocity_lag_s: float = 0.25, sigma_floor: float = 2e-4):
        self._R_base_imu = np.asarray(T_base_imu, dtype=float)[:3, :3]
        self._lag_ns = int(velocity_lag_s * 1e9)
        self._floor = float(sigma_floor)
        self._t: list[int] = []
        self._f: list[NDArray[np.float64]] = []
        self._t_prev: int | None = None
        self.rejected = 0

    def add(self, sample: ImuSample) -> None:
        """Keep one sample's specific force (ignored without one, non-finite, or not after the last)."""
        f = sample.linear_acceleration
        if f is None or (self._t and sample.t_ns <= self._t[-1]):
            return
        f = np.asarray(f, dtype=float)
        if f.shape == (3,) and np.all(np.isfinite(f)):
            self._t.append(sample.t_ns)
            self._f.append(f)

    def measure(self, t_ns: int, poses_at: PosesAt) -> GravityMeasurement | None:
        """The interval since the previous keyframe (or the first half second) ending at ``t_ns``.

        ``poses_at`` is the dead reckoning's ``T_map_base`` at given times.
        Returns None with fewer than 5 samples in the interval or a mean
        farther than 20 % from 1 g (counted in :attr:`rejected`); drops the
        samples up to ``t_ns``.
        """
        t_all = np.asarray(self._t, dtype=np.int64)
        start = self._t_prev if self._t_prev is not None else t_ns - _FIRST_WINDOW_NS
        inside = (t_all > start) & (t_all <= t_ns)
        t = t_all[inside]
        f_base = np.asarray(self._f, dtype=float).reshape(-1, 3)[inside] @ self._R_base_imu.T
        keep = int(np.searchsorted(t_all, t_ns, side="right"))
        del self._t[:keep], self._f[:keep]
        t_prev, self._t_prev = self._t_prev, t_ns
        if len(t) < _MIN_SAMPLES:
            return None
        t0 = t_prev if t_prev is not None else int(t[0])
        span_s = (t_ns - t0) * 1e-9
        ends = np.array([t0 - self._lag_ns, t0, t_ns - self._lag_ns, t_ns], dtype=np.int64)
        T_ends = poses_at(ends)
        v0 = (T_ends[1, :3, 3] - T_ends[0, :3, 3]) / (self._lag_ns * 1e-9)
        v1 = (T_ends[3, :3, 3] - T_ends[2, :3, 3]) / (self._lag_ns * 1e-9)
        accel_map = (v1 - v0) / span_s if span_s > 0 else np.zeros(3)
        R_i = poses_at(t)[:, :3, :3]
        R_k = T_ends[3, :3, :3]
        f_k = np.einsum("ji,njk,nk->ni", R_k, R_i, f_base)  # each sample in base k: R_kᵀ R_i f_i
        m = (f_k.mean(axis=0) - R_k.T @ accel_map) / STANDARD_GRAVITY_M_S2
        scatter = float(np.sqrt(np.mean(f_k.var(axis=0)) / len(t))) / STANDARD_GRAVITY_M_S2
        kinematic = float(np.linalg.norm(accel_map)) / STANDARD_GRAVITY_M_S2
        sigma = float(np.sqrt(scatter**2 + kinematic**2 + self._floor**2))
        if not _PLAUSIBLE_NORM[0] < float(np.linalg.norm(m)) < _PLAUSIBLE_NORM[1]:
            self.rejected += 1  # not m/s² of gravity (zeros, g units, a shock): no measurement
            return None
        return GravityMeasurement(m, sigma, len(t))
