"""Proprioceptive sensors: an IMU with a drifting orientation filter, and a wheel encoder.

IMU (frame ``imu``, pose ``T_W_imu = T_W_base · T_base_imu``), at times t:

* gyro ``ω = log(R(t−h)ᵀ R(t+h)) / 2h + b_g + n_g`` (rad/s, IMU frame);
* accelerometer ``f = R(t)ᵀ (p̈(t) + g ẑ) + b_a + n_a`` (m/s², specific force), p̈ by
  central differences of the exact pose with h = 2 ms;
* orientation ``R_world_imu = Rz(ψ_ref) · R_drift(t) · R(t) · Exp(n_o)``: the filter's
  world frame has an arbitrary yaw ψ_ref; R_drift is a roll/pitch/yaw random walk
  plus a linear trend (drift rates per minute as configured).

White noise of density σ (per √Hz) at rate f has standard deviation σ·√f per sample.

Encoder: cumulative count ``floor((1 + e)·(ℓ(t) + slip(t))·ticks_per_m)`` where ℓ is
the distance the wheels rolled, e the scale error and slip(t) the extra counts of
each slip episode (a raised-cosine ramp of ``slip_m`` over its duration); the
record carries ``count / ticks_per_m`` (the distance a user would compute).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pipeslam.geometry import matrix_from_rpy, quaternion_from_matrix, so3_exp, so3_log
from pipeslam.sim.motion import Motion
from pipeslam.sim.scenario import EncoderSim, ImuSim, true_extrinsic
from pipeslam.types import EncoderSample, ImuSample

__all__ = ["EncoderModel", "ImuModel", "Slip"]

FloatArray = NDArray[np.float64]
GRAVITY = 9.80665
_H = 0.002


@dataclass(frozen=True, slots=True)
class Slip:
    """A realised slip: mission times (s) and the extra distance counted (m)."""

    t_start_s: float
    t_end_s: float
    slip_m: float


class ImuModel:
    """IMU samples of one mission; biases and the drift are drawn once from ``rng``."""

    def __init__(self, spec: ImuSim, motion: Motion, rng: np.random.Generator) -> None:
        self.spec = spec
        self.motion = motion
        self.T_base_imu = true_extrinsic(spec)
        self.gyro_bias = rng.normal(0.0, spec.gyro_bias, 3)
        self.accel_bias = rng.normal(0.0, spec.accel_bias, 3)
        yaw = spec.yaw_reference_deg if spec.yaw_reference_deg is not None else rng.uniform(-180, 180)
        self.yaw_reference_deg = float(yaw)
        minutes = motion.duration_s / 60.0
        self._drift_t = np.arange(0.0, motion.duration_s + 2.0, 1.0)
        rates = np.radians([spec.drift_rp_deg_per_min, spec.drift_rp_deg_per_min, spec.drift_yaw_deg_per_min])
        walk = np.cumsum(rng.standard_normal((len(self._drift_t), 3)), axis=0) / np.sqrt(60.0)
        trend = rng.choice([-1.0, 1.0], 3) * (self._drift_t / 60.0)[:, None]
        self._drift = (walk + trend) * rates
        self.final_drift_deg = np.degrees(self._drift[-1]) if minutes > 0 else np.zeros(3)

    def _R_W_imu(self, t: FloatArray) -> FloatArray:
        return self.motion.pose(t)[:, :3, :3] @ self.T_base_imu[:3, :3]

    def samples(self, t: FloatArray, t_ns: NDArray[np.int64], rng: np.random.Generator) -> list[ImuSample]:
        """IMU samples at mission times ``t`` (N,), stamped ``t_ns``."""
        s = self.spec
        n = len(t)
        T_m, T_0, T_p = (self.motion.pose(t + k * _H) @ self.T_base_imu for k in (-1, 0, 1))
        R = T_0[:, :3, :3]
        omega = so3_log(np.einsum("nji,njk->nik", T_m[:, :3, :3], T_p[:, :3, :3])) / (2 * _H)
        acc_W = (T_p[:, :3, 3] - 2 * T_0[:, :3, 3] + T_m[:, :3, 3]) / _H**2
        acc_W[:, 2] += GRAVITY
        f = np.einsum("nji,nj->ni", R, acc_W)
        sq = np.sqrt(s.rate_hz)
        gyro = omega + self.gyro_bias + s.gyro_noise * sq * rng.standard_normal((n, 3))
        accel = f + self.accel_bias + s.accel_noise * sq * rng.standard_normal((n, 3))
        quats: list[FloatArray | None] = [None] * n
        if s.orientation:
            drift = np.stack([np.interp(t, self._drift_t, self._drift[:, k]) for k in range(3)], axis=1)
            R_ref = matrix_from_rpy(np.array([0.0, 0.0, np.radians(self.yaw_reference_deg)]))
            noise = so3_exp(np.radians(s.orientation_noise_deg) * rng.standard_normal((n, 3)))
            R_rep = R_ref @ matrix_from_rpy(drift) @ R @ noise
            quats = list(quaternion_from_matrix(R_rep))
        return [
            ImuSample(t_ns=int(t_ns[i]), orientation_xyzw=quats[i], angular_velocity=gyro[i],
                      linear_acceleration=accel[i])
            for i in range(n)
        ]


class EncoderModel:
    """Wheel-encoder samples of one mission, with scale error, quantisation and slips."""

    def __init__(self, spec: EncoderSim, motion: Motion) -> None:
        self.spec = spec
        self.motion = motion
        self.slips = [
            Slip(t0, t0 + sl.duration_s, sl.slip_m)
            for sl in spec.slips
            if motion.start_m < sl.station_m < motion.end_m
            for t0 in [motion.time_at_station(sl.station_m)]
        ]

    def slip_distance(self, t: FloatArray) -> FloatArray:
        """Extra distance counted by the slips up to times ``t`` (N,)."""
        extra = np.zeros_like(np.asarray(t, dtype=float))
        for sl in self.slips:
            x = np.clip((t - sl.t_start_s) / (sl.t_end_s - sl.t_start_s), 0.0, 1.0)
            extra += sl.slip_m * (1 - np.cos(np.pi * x)) / 2
        return extra

    def samples(self, t: FloatArray, t_ns: NDArray[np.int64]) -> list[EncoderSample]:
        """Encoder samples at mission times ``t`` (N,), stamped ``t_ns``."""
        s = self.spec
        counted = (1 + s.scale_error) * (self.motion.wheel_distance(t) + self.slip_distance(t))
        ticks = np.floor(counted * s.ticks_per_m)
        return [EncoderSample(t_ns=int(k), distance_m=float(d)) for k, d in zip(t_ns, ticks / s.ticks_per_m, strict=True)]
