"""A simulated mission: the sensor streams merged in time order, with exact ground truth.

``simulate_mission(scenario, seed)`` builds the pipe, the motion and the
sensor models; :meth:`SimulatedMission.messages` then generates the records
lazily, one second at a time (a 1 km mission never sits in memory).  Every
sensor draw comes from ``numpy.random.default_rng([seed, stream, chunk])``, so
the same seed gives the same messages however they are consumed.  The pipe and
the robot's path depend on ``pipe.seed`` only: seeds vary the sensor noise
(and the ring's frame-time jitter) over one and the same true mission.
"""

from __future__ import annotations

from collections.abc import Iterator
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pipeslam.config import load_config
from pipeslam.errors import ConfigError
from pipeslam.geometry import invert, make_transform, matrix_from_rpy, rpy_from_matrix
from pipeslam.sim.inertial import EncoderModel, ImuModel
from pipeslam.sim.lidar import simulate_scan
from pipeslam.sim.motion import Motion
from pipeslam.sim.pipe import build_pipe
from pipeslam.sim.ring import simulate_rings
from pipeslam.sim.scenario import Scenario, true_extrinsic
from pipeslam.sim.truth import anomalies_truth, centerline_truth, pieces_truth, straight_diameter
from pipeslam.types import Message, Role, Trajectory

__all__ = ["SimulatedMission", "simulate_mission"]

FloatArray = NDArray[np.float64]
_LIDAR, _RING, _IMU, _ENCODER, _MOTION, _JITTER = range(6)
_ROLE_ORDER = {Role.IMU: 0, Role.ENCODER: 1, Role.RING: 2, Role.LIDAR: 3}


def _xyz_rpy(ext: Any) -> dict[str, list[float]]:
    return {"xyz": [float(v) for v in ext.xyz], "rpy_deg": [float(v) for v in ext.rpy_deg]}


def _true_xyz_rpy(sensor: Any) -> dict[str, list[float]]:
    T = true_extrinsic(sensor)
    return {"xyz": T[:3, 3].tolist(), "rpy_deg": np.degrees(rpy_from_matrix(T[:3, :3])).tolist()}


class SimulatedMission:
    """One simulated mission (build it with :func:`simulate_mission`).

    Attributes
    ----------
    scenario, seed : what it was made from.
    pipe, motion, imu, encoder : the models (world frame W: z up, pipe start at the origin).
    T_map_W : (4, 4) the map frame (first base pose, levelled, yaw 0) from W.
    start_ns : stamp of mission time 0.
    """

    def __init__(self, scenario: Scenario, seed: int) -> None:
        if int(seed) < 0 or scenario.pipe.seed < 0:
            raise ConfigError(f"--seed {seed} / pipe.seed {scenario.pipe.seed}: seeds must be 0 or more")
        self.scenario = scenario
        self.seed = int(seed)
        self.pipe = build_pipe(scenario.pipe, scenario.length_m)
        self.motion = Motion(scenario.robot, self.pipe, np.random.default_rng([scenario.pipe.seed, _MOTION]))
        self.imu = ImuModel(scenario.imu, self.motion, self._rng(_IMU, -1))
        self.encoder = EncoderModel(scenario.encoder, self.motion)
        self.start_ns = round(scenario.start_time_s * 1e9)
        T0 = self.motion.pose(np.zeros(1))[0]
        yaw0 = np.arctan2(T0[1, 0], T0[0, 0])
        self.T_map_W = invert(make_transform(matrix_from_rpy([0.0, 0.0, yaw0]), T0[:3, 3]))
        sensor = scenario.lidar if scenario.sensor == "lidar" else scenario.ring
        self.T_base_sensor = true_extrinsic(sensor)
        self.frame_times_s = self._frame_times()

    def _rng(self, stream: int, chunk: int) -> np.random.Generator:
        return np.random.default_rng([self.seed, stream, chunk + 1])

    def _stamp(self, t: FloatArray) -> NDArray[np.int64]:
        return self.start_ns + np.round(np.asarray(t) * 1e9).astype(np.int64)

    def _frame_times(self) -> FloatArray:
        sc, dur = self.scenario, self.motion.duration_s
        if sc.sensor == "lidar":
            period = 1.0 / sc.lidar.frame_rate_hz
            return np.arange(0.0, dur - period + 1e-9, period)
        period = 1.0 / sc.ring.rate_hz
        t = np.arange(0.0, dur, period)
        jitter = self._rng(_JITTER, 0).normal(0.0, sc.ring.jitter_ms * 1e-3, len(t))
        return np.clip(t + np.clip(jitter, -0.3 * period, 0.3 * period), 0.0, dur)

    def _sensor_pose(self, t: FloatArray) -> FloatArray:
        return self.motion.pose(t) @ self.T_base_sensor

    # ------------------------------------------------------------------ streams
    def messages(self) -> Iterator[Message]:
        """All records in time order (IMU, encoder, then the LiDAR or ring stream)."""
        chunks = int(np.ceil(self.motion.duration_s)) + 1
        for c in range(chunks):
            batch = self._chunk(c, float(c), float(c + 1))
            batch.sort(key=lambda m: (m.t_ns, _ROLE_ORDER[m.role]))
            yield from batch

    def _chunk(self, c: int, a: float, b: float) -> list[Message]:
        sc, dur = self.scenario, self.motion.duration_s
        out: list[Message] = []
        t_imu = np.arange(np.ceil(a * sc.imu.rate_hz), np.ceil(min(b, dur + 1e-9) * sc.imu.rate_hz)) / sc.imu.rate_hz
        t_imu = t_imu[t_imu <= dur]
        if t_imu.size:
            recs = self.imu.samples(t_imu, self._stamp(t_imu), self._rng(_IMU, c))
            out += [Message(Role.IMU, sc.imu.topic, r) for r in recs]
        t_enc = np.arange(np.ceil(a * sc.encoder.rate_hz), np.ceil(min(b, dur + 1e-9) * sc.encoder.rate_hz)) / sc.encoder.rate_hz
        t_enc = t_enc[t_enc <= dur]
        if t_enc.size:
            out += [Message(Role.ENCODER, sc.encoder.topic, r) for r in self.encoder.samples(t_enc, self._stamp(t_enc))]
        ft = self.frame_times_s
        sel = np.flatnonzero((ft >= a) & (ft < b))
        if sel.size == 0:
            return out
        if sc.sensor == "lidar":
            rng = self._rng(_LIDAR, c)
            for k in sel:
                scan = simulate_scan(sc.lidar, self.pipe, self._sensor_pose, float(ft[k]), int(self._stamp(ft[k])), rng)
                out.append(Message(Role.LIDAR, sc.lidar.topic, scan))
        else:
            t = ft[sel]
            obstacles = np.array([o.station_m for o in self.pipe.anomalies if o.kind == "obstacle"])
            s = self.motion.station(t)
            gap = obstacles[None, :] - s[:, None]
            ahead = np.asarray(((gap > 0) & (gap < sc.ring.reflection_range_m)).any(axis=1), dtype=bool)
            frames = simulate_rings(sc.ring, self.pipe, self._sensor_pose, t, self._stamp(t), self._rng(_RING, c), ahead)
            out += [Message(Role.RING, sc.ring.topic, f) for f in frames]
        return out

    # -------------------------------------------------------------------- truth
    def truth_pose(self, t_ns: NDArray[np.int64]) -> FloatArray:
        """True ``T_map_base`` (N, 4, 4) at any stamps (ns)."""
        t = np.asarray((np.asarray(t_ns, dtype=np.int64) - self.start_ns) * 1e-9, dtype=float)
        return np.matmul(self.T_map_W, self.motion.pose(t))

    @cached_property
    def truth_trajectory(self) -> Trajectory:
        """True base poses in the map frame at every LiDAR/ring frame stamp."""
        stamps = np.unique(self._stamp(self.frame_times_s))
        return Trajectory(t_ns=stamps, T_map_base=self.truth_pose(stamps))

    @cached_property
    def truth(self) -> dict[str, Any]:
        """The content of truth.json (``format`` is filled in by the writer)."""
        sc, origin = self.scenario, self.motion.start_m
        sec = self.start_ns * 1e-9
        return {
            "scenario": sc.name, "seed": self.seed, "sensor": sc.sensor, "format": None,
            "start_time_s": sec, "duration_s": self.motion.duration_s,
            "distance_m": float(self.motion.wheel_distance(np.array([self.motion.duration_s]))[0]),
            "chainage_end_m": self.motion.end_m - origin,
            "diameter_m": straight_diameter(self.pipe),
            "pipe_length_m": self.pipe.length_m,
            "pieces": pieces_truth(self.pipe, origin),
            "anomalies": anomalies_truth(self.pipe, origin, sc.pipe.end.kind),
            "slips": [{"t_start_s": sec + s.t_start_s, "t_end_s": sec + s.t_end_s, "slip_m": s.slip_m}
                      for s in self.encoder.slips],
            "extrinsics": {k: _true_xyz_rpy(v) for k, v in (("lidar", sc.lidar), ("imu", sc.imu), ("ring", sc.ring))},
            "extrinsics_nominal": {"lidar": _xyz_rpy(sc.lidar.extrinsic), "imu": _xyz_rpy(sc.imu.extrinsic),
                                   "ring": _xyz_rpy(sc.ring.extrinsic)},
            "ring_calibration": {"focal_px": sc.ring.focal_px + sc.ring.focal_error_px,
                                 "cone_half_angle_deg": sc.ring.cone_half_angle_deg + sc.ring.cone_half_angle_error_deg,
                                 "baseline_m": sc.ring.baseline_m + sc.ring.baseline_error_m},
            "encoder": {"ticks_per_m": sc.encoder.ticks_per_m, "scale_error": sc.encoder.scale_error},
            "imu": {"yaw_reference_deg": self.imu.yaw_reference_deg,
                    "gyro_bias_rad_s": self.imu.gyro_bias.tolist(),
                    "accel_bias_m_s2": self.imu.accel_bias.tolist(),
                    "final_drift_rpy_deg": np.asarray(self.imu.final_drift_deg).tolist()},
            "T_map_world": self.T_map_W.tolist(),
            "centerline": centerline_truth(self.pipe, origin, self.T_map_W),
        }

    @cached_property
    def mission_config(self) -> dict[str, Any]:
        """The mission.yaml a user would write (nominal extrinsics and calibration, no noise levels)."""
        sc = self.scenario
        cfg: dict[str, Any] = {
            "imu": {"extrinsic": _xyz_rpy(sc.imu.extrinsic)},
            "encoder": {"ticks_per_m": sc.encoder.ticks_per_m, "wheel_radius_m": sc.encoder.wheel_radius_m},
            "pipe": {"nominal_diameter_m": sc.pipe.diameter_m},
        }
        if sc.sensor == "lidar":
            T = self._sensor_pose(np.zeros(1))[0]
            proj = self.pipe.centerline.project(T[None, :3, 3])
            r_min = float(np.min(self.pipe.pieces[:, 2:4]))
            near = (r_min - float(proj.rho[0])) / np.sin(np.radians(sc.lidar.fov_deg / 2))
            min_range = float(max(sc.lidar.blind_m, round(0.5 * near, 2)))
            cfg["lidar"] = {"extrinsic": _xyz_rpy(sc.lidar.extrinsic), "min_range_m": min_range,
                            "max_range_m": max(8.0, min_range + 1.0)}
        else:
            r = sc.ring
            cfg["ring"] = {"focal_px": r.focal_px, "cone_half_angle_deg": r.cone_half_angle_deg,
                           "baseline_m": r.baseline_m, "center_px": list(r.center_px),
                           "invalid_value": r.invalid_value, "extrinsic": _xyz_rpy(r.extrinsic)}
        load_config(base=cfg)
        return cfg


def simulate_mission(scenario: Scenario, seed: int) -> SimulatedMission:
    """Build the simulated mission of ``scenario`` with noise ``seed`` (geometry uses ``pipe.seed``)."""
    return SimulatedMission(scenario, seed)
