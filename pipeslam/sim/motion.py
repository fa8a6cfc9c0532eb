"""The robot's true motion: a speed profile along the pipe and the base pose it implies.

Time ``t`` is seconds since the mission start.  The station is closed-form in
t: the schedule is a list of phases (standing, accelerating, cruising,
braking), each with a raised-cosine speed ``v(τ) = v0 + (v1 − v0)(1 − cos πτ/T)/2``,
so ``s(τ) = s0 + v0 τ + (v1 − v0)/2 (τ − T/π sin πτ/T)``.  The base pose in the
pipe's world frame W (z up) is

    R_W_base = F(s) · Rx(ψ(t)) · Rz(skew_yaw) · Ry(skew_pitch) · R_wobble(t)
    p_W_base = c(s) + F(s) · Rx(ψ(t)) · [0, y_lat + w_y(t), −(R(s) − h) + w_z(t)]

with ``F = [t, e_y, e_z]`` the centerline frame, ψ(s) the roll about the pipe axis
(the robot climbing the wall, varying along the pipe), h the base height above the wall and w the
vibration (scaled by the speed, so the robot is still when standing).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from pipeslam.errors import ConfigError
from pipeslam.geometry import make_transform, matrix_from_rpy
from pipeslam.sim.pipe import Pipe
from pipeslam.sim.scenario import RobotSpec

__all__ = ["Motion"]

FloatArray = NDArray[np.float64]


def _rpy_matrices(rpy: FloatArray) -> FloatArray:
    """``Rz(yaw)·Ry(pitch)·Rx(roll)`` (N, 3, 3) of ``rpy`` (N, 3) rad, written out for speed."""
    cr, sr = np.cos(rpy[:, 0]), np.sin(rpy[:, 0])
    cp, sp = np.cos(rpy[:, 1]), np.sin(rpy[:, 1])
    cy, sy = np.cos(rpy[:, 2]), np.sin(rpy[:, 2])
    return np.stack([
        np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], axis=-1),
        np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], axis=-1),
        np.stack([-sp, cp * sr, cp * cr], axis=-1),
    ], axis=-2)


class Motion:
    """The true base trajectory of one mission, evaluated at any times (vectorised).

    Parameters
    ----------
    robot : the robot part of the scenario.
    pipe : the pipe it drives through.
    rng : draws the leg speeds and the vibration phases.
    """

    def __init__(self, robot: RobotSpec, pipe: Pipe, rng: np.random.Generator) -> None:
        self.robot = robot
        self.pipe = pipe
        self.start_m = robot.start_m
        end = robot.start_m + robot.travel_m if robot.travel_m else pipe.length_m - robot.end_margin_m
        if end > pipe.length_m or end <= robot.start_m:
            raise ConfigError(
                f"robot: start_m={robot.start_m} and travel_m={robot.travel_m} do not fit in a "
                f"{pipe.length_m:.3f} m pipe"
            )
        self.end_m = end
        self._phases = self._schedule(rng)
        self.duration_s = float(self._phases[-1, 0] + self._phases[-1, 1])
        self._wobble_phase = rng.uniform(0, 2 * np.pi, size=10)
        self._grid = np.linspace(0.0, self.duration_s, max(int(self.duration_s * 100), 2) + 1)
        p = np.concatenate([self._pose(g, wobble=False)[:, :3, 3]
                            for g in np.array_split(self._grid, max(1, len(self._grid) // 20000))])
        self._rolled = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])

    def _schedule(self, rng: np.random.Generator) -> FloatArray:
        r = self.robot
        stops = sorted((st for st in r.stops if self.start_m < st.station_m < self.end_m), key=lambda st: st.station_m)
        marks = [self.start_m, *[st.station_m for st in stops], self.end_m]
        waits = [st.duration_s for st in stops] + [r.standstill_s]
        rows: list[tuple[float, float, float, float, float]] = []  # t0, T, v0, v1, s0
        t, s = 0.0, self.start_m
        if r.standstill_s > 0:
            rows.append((t, r.standstill_s, 0.0, 0.0, s))
            t += r.standstill_s
        for a, b, wait in zip(marks[:-1], marks[1:], waits, strict=True):
            dist = b - a
            v = r.speed_mps * (1 + rng.uniform(-r.speed_jitter, r.speed_jitter))
            v = min(v, dist / r.ramp_s)
            cruise = (dist - v * r.ramp_s) / v
            for T, v0, v1 in ((r.ramp_s, 0.0, v), (cruise, v, v), (r.ramp_s, v, 0.0)):
                if T > 1e-9:
                    rows.append((t, T, v0, v1, s))
                    t += T
                    s += (v0 + v1) / 2 * T
            if wait > 0:
                rows.append((t, wait, 0.0, 0.0, s))
                t += wait
        return np.asarray(rows, dtype=float)

    def _phase(self, t: FloatArray) -> tuple[FloatArray, FloatArray]:
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration_s)
        k = np.clip(np.searchsorted(self._phases[:, 0], t, side="right") - 1, 0, len(self._phases) - 1)
        return self._phases[k], t - self._phases[k, 0]

    def station(self, t: FloatArray) -> FloatArray:
        """Pipe station s(t) (N,) of the base, metres."""
        ph, tau = self._phase(t)
        T, v0, v1 = ph[:, 1], ph[:, 2], ph[:, 3]
        return ph[:, 4] + v0 * tau + (v1 - v0) / 2 * (tau - T / np.pi * np.sin(np.pi * tau / T))

    def speed(self, t: FloatArray) -> FloatArray:
        """Speed ds/dt (N,) along the axis, m/s."""
        ph, tau = self._phase(t)
        return ph[:, 2] + (ph[:, 3] - ph[:, 2]) * (1 - np.cos(np.pi * tau / ph[:, 1])) / 2

    def time_at_station(self, s: float) -> float:
        """First time the base reaches station ``s`` (clipped to the mission)."""
        k = min(int(np.searchsorted(self.station(self._grid), s)), len(self._grid) - 1)
        return float(self._grid[k])

    def _pose(self, t: FloatArray, wobble: bool) -> FloatArray:
        r = self.robot
        t = np.atleast_1d(np.asarray(t, dtype=float))
        s = self.station(t)
        c, tan, e_y, e_z = self.pipe.centerline.frame(s)
        F = np.stack([tan, e_y, e_z], axis=-1)
        psi = np.radians(r.roll_deg + r.roll_amplitude_deg * np.sin(2 * np.pi * s / r.roll_period_m))
        zeros = np.zeros_like(t)
        R_roll = _rpy_matrices(np.stack([psi, zeros, zeros], axis=1))
        offset = np.stack([zeros, zeros + r.lateral_offset_m, -(self.pipe.nominal_radius(s) - r.base_height_m)], axis=1)
        rpy_w = np.zeros((len(t), 3))
        if wobble:
            gain = self.speed(t) / r.speed_mps
            w = 2 * np.pi * r.wobble_hz * t
            ph = self._wobble_phase
            osc = np.stack([np.sin(w * (1 + 0.37 * k) + ph[k]) for k in range(5)], axis=1) * gain[:, None]
            offset[:, 1] += r.wobble_m * osc[:, 0]
            offset[:, 2] += r.wobble_m * osc[:, 1]
            rpy_w = np.radians(r.wobble_deg) * osc[:, 2:5]
        R_skew = matrix_from_rpy(np.radians([0.0, r.skew_pitch_deg, r.skew_yaw_deg]))
        FR = F @ R_roll
        R = FR @ R_skew @ _rpy_matrices(rpy_w)
        p = c + np.einsum("nij,nj->ni", FR, offset)
        return make_transform(R, p)

    def pose(self, t: FloatArray) -> FloatArray:
        """``T_W_base`` (N, 4, 4) at times ``t`` (N,) s, in the pipe's world frame W."""
        return self._pose(t, wobble=True)

    def wheel_distance(self, t: FloatArray) -> FloatArray:
        """Distance rolled by the wheels up to times ``t``: path length of the vibration-free base."""
        return np.interp(np.asarray(t, dtype=float), self._grid, self._rolled)
