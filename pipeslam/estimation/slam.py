"""pipeslam's estimator: a streaming factor graph over keyframes and pipe pieces.

The recipe, one keyframe at a time (the same in batch and online mode; only
the smoother differs, :mod:`pipeslam.estimation.smoother`):

1. encoder + IMU dead reckoning predicts ``T_map_base`` at the keyframe;
2. wheel-inertial odometry between consecutive keyframes: the encoder's
   translation along the IMU heading, scaled by the encoder's unknown scale
   ``C(0)`` = [scale, travel yaw, travel pitch] (custom factor, robust kernel
   so a slip becomes an outlier; a base mounted askew to the wheels crabs), and
   the IMU's relative rotation (built-in rotation-only between factor);
3. the IMU's gravity direction: a built-in ``AttitudeFactorPose3`` from its
   orientation output, whose σ grows with the filter's drift (2 and 3:
   :mod:`pipeslam.estimation.odometry_factors`), and the accelerometer's mean
   specific force over the keyframe, the base's own acceleration removed, with
   the accelerometer's bias ``G(0)`` (:mod:`pipeslam.estimation.gravity`,
   :mod:`pipeslam.factors.accel`), which does not drift;
4. LiDAR only: the front end's registration of the keyframe against its
   local map, as a ``BetweenFactorPose3`` with the registration's
   information, checked against the encoder along the axis and, where the
   axis is fitted, kept only along the axis (marginal information)
   (:mod:`pipeslam.estimation.lidar_icp`);
5. the keyframe's local cylinder fit (over ``estimator.axis_window_m`` ahead,
   cut to its near half where the wall bends inside it,
   :mod:`pipeslam.estimation.axis_window`) ties the pose to the current pipe piece's
   axis frame ``A(j)`` (:mod:`pipeslam.estimation.axis_factors`; exact axis-line factor,
   :mod:`pipeslam.factors.axis_line`, with the fit's own 4×4 covariance plus the
   keyframe's frame misregistration)
   and a prior on its radius ``R(j)``; a new piece starts when two consecutive
   fits turn by more than ``estimator.piece_max_angle_deg`` and three of their
   direction sigmas (in the graph's map frame or the dead reckoning's,
   :mod:`pipeslam.estimation.pieces`), or the piece grows longer than
   ``estimator.piece_max_length_m``; consecutive pieces are joined by a joint
   factor (origin on the previous axis, small deflection) or, across a bend,
   by a coplanarity factor;
6. ring only: a keyframe whose wall misfits a cylinder (inside a bend) is
   fitted by a torus and tied to the bend's torus landmark ``B(j)``, ``Q(j)``
   (:mod:`pipeslam.estimation.bends`); with the IMU's heading change the torus
   fixes the arc travelled, so the bend observes the encoder's scale, which no
   straight pipe does;
7. LiDAR only: a keyframe that sees an open pipe end measures its rim, tied to
   an end landmark ``E(i)`` shared by the consecutive keyframes that see it
   (:mod:`pipeslam.estimation.pipe_end_landmarks`).

Sensor data waits in a queue until the dead reckoning has reached its time,
so deskew and keyframe poses never extrapolate.
"""

from __future__ import annotations

import logging
import time
from collections import deque
from dataclasses import dataclass, field
from functools import partial

import gtsam
import numpy as np
from numpy.typing import NDArray

from pipeslam.config import PipeslamConfig
from pipeslam.cylinder import axis_frame
from pipeslam.errors import EstimationError
from pipeslam.estimation.axial_links import keyframe_profile, make_axial_linker
from pipeslam.estimation.axis_factors import AxisFactors
from pipeslam.estimation.axis_window import straight_window
from pipeslam.estimation.bends import BendTracker
from pipeslam.estimation.deadreckoning import DeadReckoning
from pipeslam.estimation.gravity import STANDARD_GRAVITY_M_S2, AccelGravity
from pipeslam.estimation.keyframe_store import Keyframe, place_map, weak_information
from pipeslam.estimation.lidar_icp import IcpCheck
from pipeslam.estimation.odometry_factors import (
    add_first_keyframe,
    add_wheel_inertial,
    attitude_factor,
)
from pipeslam.estimation.pipe_end import RimMeasurement
from pipeslam.estimation.pipe_end_landmarks import PipeEnds
from pipeslam.estimation.ring_keyframes import build_ring_keyframe, start_fit
from pipeslam.estimation.slip_hypotheses import labelled_slip_starts
from pipeslam.estimation.smoother import make_smoother
from pipeslam.factors.accel import make_accel_bias_prior, make_accel_gravity_factor
from pipeslam.factors.keys import C, G, R, X
from pipeslam.frontend.axial_profile import AxialProfile
from pipeslam.frontend.icp_information import Registration
from pipeslam.frontend.lidar_preprocess import voxel_downsample
from pipeslam.geometry import invert
from pipeslam.memory import release_free_memory
from pipeslam.products import RunProducts
from pipeslam.types import EncoderSample, ImuSample, LidarScan, Message, RingFrame, Trajectory

__all__ = ["PipeSlam", "PoseUpdate"]

log = logging.getLogger(__name__)


@dataclass(slots=True)
class PoseUpdate:
    """What the online mode reports after each keyframe."""

    t_ns: int
    T_map_base: NDArray[np.float64]
    diameter_m: float | None
    keyframe: int


@dataclass(slots=True)
class _RingBucket:
    """The raw ring frames of the keyframe being collected (processed as one batch when it closes),
    and the encoder distance at the first of them (fixed once the dead reckoning has reached it)."""

    frames: list[RingFrame] = field(default_factory=list)
    start_distance_m: float = 0.0


class PipeSlam:
    """Feed a mission's messages in time order; :meth:`finish` returns the products.

    Parameters
    ----------
    config : PipeslamConfig
        The resolved configuration.
    mode : "batch" or "online"
        Whole-mission smoothing, or a fixed-lag window as on the robot.
    sensor : "lidar" or "ring"
        Which exteroceptive stream the mission carries.
    """

    def __init__(self, config: PipeslamConfig, mode: str, sensor: str):
        self.config = config
        self.mode = mode
        self.sensor = sensor
        est = config.estimator
        self._est = est
        self._dr = DeadReckoning(config.imu.extrinsic.T_base_sensor)
        self._gravity = (
            AccelGravity(config.imu.extrinsic.T_base_sensor, sigma_floor=np.radians(est.accel_sigma_floor_deg))
            if est.accel_gravity
            else None
        )
        self._has_accel_bias = False  # G(0) is in the graph once the first gravity measurement came
        self._smoother = make_smoother(mode, est.online_lag_m)
        self._keyframes: list[Keyframe] = []
        self._pending: deque[LidarScan | RingFrame] = deque()
        self._T_pred: list[NDArray[np.float64]] = []
        self._updates: list[PoseUpdate] = []
        self._update_seconds: list[float] = []
        self._work_start: float | None = None
        self._axial = make_axial_linker(est) if sensor == "lidar" else None  # long-baseline axial links
        if sensor == "lidar":
            from pipeslam.frontend.lidar import LidarFrontend

            self._lidar = LidarFrontend(config)
            self._icp = IcpCheck(
                est.icp_information_scale, est.icp_check_keyframes, est.icp_cylinder_blind_only,
                correlated_keyframes=config.frontend.lidar.local_map_keyframes,
            )
            self._ends = PipeEnds(est, config.frontend.lidar.voxel_m)
            self._axis = AxisFactors(est, config.frontend.lidar)
        elif sensor == "ring":
            from pipeslam.frontend.ring import RingFrontend

            self._ring = RingFrontend(config)
            self._bucket = _RingBucket()
            bends = BendTracker(est.bend_max_points, est.bend_sigma_scale, est.bend_max_misfit,
                                est.keyframe_jitter_m) if est.bend_torus else None  # torus factors in bends
            self._axis = AxisFactors(est, None, self._ring.T_base_ring[:3, 0], bends)
        else:
            raise EstimationError(f"unknown sensor {sensor!r}: expected lidar or ring")

    # --- input -------------------------------------------------------------
    def feed(self, msg: Message) -> PoseUpdate | None:
        """Take one message; returns the new pose after a keyframe closed, else None."""
        record = msg.record
        n_before = len(self._updates)
        if isinstance(record, ImuSample):
            self._dr.add_imu(record)
            if self._gravity is not None:
                self._gravity.add(record)
        elif isinstance(record, EncoderSample):
            self._dr.add_encoder(record)
        elif isinstance(record, LidarScan | RingFrame):
            self._pending.append(record)
        self._drain()
        return self._updates[-1] if len(self._updates) > n_before else None

    def _drain(self, final: bool = False) -> None:
        ready = self._dr.ready_until_ns
        while self._pending and ready is not None:
            record = self._pending[0]
            end = record.t_ns
            if isinstance(record, LidarScan) and len(record):
                end += int(record.point_offset_ns.max(initial=0))
            if end > ready and not final:
                return
            self._pending.popleft()
            if self._work_start is None:
                self._work_start = time.perf_counter()
            if isinstance(record, LidarScan):
                kf = self._lidar.add_scan(record, self._dr.poses_at)
                if kf is not None:
                    self._lidar_keyframe(kf)
            else:
                self._ring_frame(record)

    # --- LiDAR ----------------------------------------------------------------
    def _lidar_keyframe(self, kf) -> None:
        wall = kf.points_base[kf.wall_mask]
        sigma = kf.point_sigma_m[kf.wall_mask]
        map_points = voxel_downsample(kf.points_base, self._est.map_voxel_m)
        window = straight_window(  # cut short where the wall bends inside it (a deflected joint ahead)
            wall, sigma, self._est.axis_window_m, min_points=self.config.frontend.lidar.fit_min_points,
            floor_rad=np.radians(self._est.axis_sigma_floor_deg), init=self._axis.last_fit,
        )
        rim = self._ends.measure(kf, wall)
        raw = kf.points_raw_base if kf.points_raw_base is not None else kf.points_base
        axial = keyframe_profile(raw, kf.fit, self._est) if self._axial is not None else None
        self._add_keyframe(kf.t_ns, wall, sigma, window, map_points, None, registration=kf.registration, rim=rim,
                           axial=axial)

    # --- ring ----------------------------------------------------------------
    def _ring_frame(self, frame: RingFrame) -> None:
        """Collect a raw frame; close the keyframe after ``keyframe_distance_m`` or ``keyframe_max_interval_s``."""
        bucket = self._bucket
        d = float(self._dr.distance_at(np.array([frame.t_ns]))[0])
        if not bucket.frames:
            bucket.start_distance_m = d
        bucket.frames.append(frame)
        span_s = (frame.t_ns - bucket.frames[0].t_ns) * 1e-9
        moved = abs(d - bucket.start_distance_m)
        if moved >= self._est.keyframe_distance_m or span_s >= self._est.keyframe_max_interval_s:
            self._close_ring_keyframe()

    def _close_ring_keyframe(self) -> None:
        """The collected frames through the front end at once (:mod:`pipeslam.estimation.ring_keyframes`)."""
        bucket, self._bucket = self._bucket, _RingBucket()
        if not bucket.frames:
            return
        # each point's σ along the wall normal of the last fitted axis (the base need not
        # ride on the axis); base x through the base origin until a fit exists
        last = self._axis.last_fit
        guess = None if last is None else gtsam.Pose3(axis_frame(last.point, last.direction))
        kf = build_ring_keyframe(self._ring, bucket.frames, self._dr.poses_at, guess)
        if kf is None:
            return
        if last is None:  # the axis fit starts from the rings' own walls instead of a RANSAC search
            self._axis.last_fit = last = start_fit(kf)
        # a warm-started fit needs only the subsample; a cold start (RANSAC on point normals) the dense rings
        use = kf.fit if last is not None else kf.wall
        self._add_keyframe(
            kf.t_ns, kf.points_base[use], kf.sigma_m[use], None, kf.points_base, kf.sigma_m, n_frames=kf.n_frames,
            point_frame=kf.frame[use],
        )

    # --- the graph -----------------------------------------------------------
    def _add_keyframe(
        self,
        t_ns: int,
        wall_base: NDArray[np.float64],
        wall_sigma: NDArray[np.float64],
        fit_window: NDArray[np.bool_] | None,
        map_points_base: NDArray[np.float64],
        map_sigma: NDArray[np.float64] | None,
        n_frames: int = 1,
        registration: Registration | None = None,
        rim: RimMeasurement | None = None,
        axial: AxialProfile | None = None,
        point_frame: NDArray[np.int64] | None = None,
    ) -> None:
        est = self._est
        k = len(self._keyframes)
        T_pred = self._dr.poses_at(np.array([t_ns]))[0]
        distance = float(self._dr.distance_at(np.array([t_ns]))[0])
        factors = gtsam.NonlinearFactorGraph()
        values = gtsam.Values()
        stamps: dict[int, float] = {}
        current = self._smoother.current()
        step = abs(distance - self._keyframes[-1].distance_m) if k else 0.0
        interval_s = (t_ns - self._keyframes[-1].t_ns) * 1e-9 if k else 1.0
        if k == 0:
            T_init = T_pred
            add_first_keyframe(factors, values, est, T_pred, distance)
        else:
            T_prev_est = current.atPose3(X(k - 1)).matrix()
            T_rel = invert(self._T_pred[-1]) @ T_pred
            T_init, sig_along = add_wheel_inertial(factors, est, k, T_prev_est, T_rel, step, interval_s)
            if registration is not None:
                T_init = self._add_icp(factors, k, registration, T_rel, T_init, sig_along, current)
        up = self._dr.up_in_base(t_ns)
        if up is not None:
            elapsed = (t_ns - self._keyframes[0].t_ns) * 1e-9 if k else 0.0
            factors.add(attitude_factor(est, k, up, step, elapsed, interval_s))
        self._add_gravity(factors, values, stamps, k, t_ns, distance)
        values.insert(X(k), gtsam.Pose3(T_init))
        if self._axial is not None:
            for link in self._axial.links(k, axial, distance, T_init, current):
                factors.add(link)
        stamps[X(k)] = distance
        stamps[C(0)] = distance  # the wheel calibration lives as long as the mission
        fit_points = wall_base if fit_window is None else wall_base[fit_window]
        fit_sigma = wall_sigma if fit_window is None else wall_sigma[fit_window]
        self._axis.add(factors, values, stamps, current, k, T_init, T_pred[:3, :3], fit_points, fit_sigma, distance,
                       n_frames, point_frame)
        if rim is not None:
            self._ends.add(factors, values, stamps, current, k, T_init, rim, distance)
        self._smoother.add(factors, values, stamps)
        self._T_pred.append(T_pred)
        sigma = map_sigma if map_sigma is not None else None
        eigenvalues = None if registration is None else registration.eigenvalues
        self._keyframes.append(Keyframe(k, t_ns, distance, map_points_base, sigma, eigenvalues))
        estimate = self._smoother.current()
        T_now = estimate.atPose3(X(k)).matrix()
        self._axis.pieces.remember(estimate)
        piece = self._axis.pieces.current
        # a piece no fit has touched for a window's travel has left it: its last estimate stands
        diameter = 2.0 * piece.radius_m if piece is not None else None
        self._updates.append(PoseUpdate(t_ns, T_now, diameter, k))
        if self._work_start is not None:
            self._update_seconds.append(time.perf_counter() - self._work_start)
            self._work_start = None

    def _add_gravity(self, factors, values, stamps, k: int, t_ns: int, distance: float) -> None:
        """The accelerometer's gravity factor on X(k) and the bias G(0) (its prior with the first one)."""
        if self._gravity is None:
            return
        measured = self._gravity.measure(t_ns, self._dr.poses_at)
        if measured is not None:
            if not self._has_accel_bias:
                values.insert(G(0), np.zeros(3))
                factors.add(make_accel_bias_prior(G(0), self._est.accel_bias_sigma_m_s2 / STANDARD_GRAVITY_M_S2))
                self._has_accel_bias = True
            factors.add(make_accel_gravity_factor(X(k), G(0), measured.specific_force_over_g, measured.sigma))
        if self._has_accel_bias:
            stamps[G(0)] = distance  # the bias lives as long as the mission

    def _add_icp(self, factors, k, registration: Registration, T_rel, T_init, sig_along, current):
        """The front end's registration as an ICP factor on X(k-1), X(k); returns the pose to start from.

        A registration that disagrees with the encoder beyond the check's
        width (:class:`pipeslam.estimation.lidar_icp.IcpCheck`) leaves the
        dead-reckoned start ``T_init``; otherwise X(k) starts at X(k-1)·T_prev_curr.
        """
        scale = float(current.atVector(C(0))[0]) if current.exists(C(0)) else 1.0
        last = self._axis.last_fit
        axis = None if last is None else (last.direction, last.point)
        icp = self._icp.factor(
            X(k - 1), X(k), registration, T_rel[:3, 3], sig_along, scale, axis, wall_in_graph=self._axis.wall_keyframe == k - 1
        )
        factors.add(icp.factor)
        if icp.slid:
            log.debug("keyframe %d: ICP disagrees with the encoder by %.1f sigma", k, icp.z)
            return T_init
        return current.atPose3(X(k - 1)).matrix() @ registration.T_target_source

    # --- output ----------------------------------------------------------------
    def finish(self) -> RunProducts:
        """Flush what is pending, solve, and return trajectory, map and pieces."""
        self._dr.finish_imu()
        self._drain(final=True)
        if self.sensor == "lidar":
            kf = self._lidar.flush(self._dr.poses_at)
            if kf is not None:
                self._lidar_keyframe(kf)
        else:
            self._close_ring_keyframe()
        if not self._keyframes:
            raise EstimationError("no keyframe could be made: the mission has no usable sensor data")
        keys = [X(kf.index) for kf in self._keyframes]
        piece_keys = [R(p.index) for p in self._axis.pieces.pieces]
        alternatives = None
        if self.mode == "batch" and self._axial is not None and self._est.slip_hypotheses:
            alternatives = partial(labelled_slip_starts, links=self._axial.records, n_keyframes=len(self._keyframes))
        result = self._smoother.finish(keys, piece_keys, alternatives)
        T = np.stack([result.poses[key] for key in keys])
        cov = np.stack([result.covariances[key] for key in keys])
        t = np.array([kf.t_ns for kf in self._keyframes], dtype=np.int64)
        points_map, point_sigma, pose_index = place_map(self._keyframes, T)
        release_free_memory()  # the last keyframes' small arrays, freed, would stay resident
        self._axis.pieces.remember(result.values)
        shared = self._est.radius_sigma_systematic_m ** 2  # a mission-wide bias no keyframe count averages away
        sigmas_r = {
            j: float(np.sqrt(result.covariances[R(j)][0, 0] + shared))
            for j in range(len(self._axis.pieces.pieces))
            if R(j) in result.covariances
        }
        pieces = self._axis.pieces.estimates(sigmas_r, self._est.joint_max_deflection_deg)
        return RunProducts(
            method="pipeslam", mode=self.mode, sensor=self.sensor,  # type: ignore[arg-type]
            trajectory=Trajectory(t, T, cov), points_map=points_map,
            point_sigma_m=point_sigma, point_pose_index=pose_index, pieces=pieces,
            weak_information=weak_information(self._keyframes),
            keyframe_update_s=np.asarray(self._update_seconds),
            notes=[*result.accepted, *self._gravity_notes()],
        )

    def _gravity_notes(self) -> list[str]:
        """What the user should know about the accelerometer's gravity factors."""
        if self._gravity is None or not self._gravity.rejected:
            return []
        return [
            f"{self._gravity.rejected} keyframes' mean accelerometer reading was not within 20 % of 1 g "
            "(linear_acceleration not in m/s²?); their tilt comes from the IMU orientation alone"
        ]
