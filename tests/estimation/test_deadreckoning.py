"""Encoder + IMU dead reckoning against closed-form paths."""

from __future__ import annotations

import numpy as np
import pytest

from pipeslam.errors import EstimationError
from pipeslam.estimation.deadreckoning import DeadReckoning, gravity_aligned_rotation
from pipeslam.geometry import (
    matrix_from_quaternion,
    matrix_from_rpy,
    matrix_from_unit_quaternions,
    quaternion_from_matrix,
    quaternion_multiply,
    rpy_from_matrix,
    transform_from_xyz_rpy_deg,
)
from pipeslam.types import EncoderSample, ImuSample


def _circle_mission(
    radius: float, speed: float, yaw_offset: float, T_base_imu: np.ndarray, rate_hz: float = 200.0
):
    """A robot driving a horizontal circle (counter-clockwise) from the origin."""
    t = np.arange(0.0, 10.0, 1.0 / rate_hz)
    yaw = speed * t / radius
    R_world_base = matrix_from_rpy(
        np.column_stack([np.zeros_like(t), np.zeros_like(t), yaw + yaw_offset])
    )
    R_world_imu = R_world_base @ T_base_imu[:3, :3]
    imu = [
        ImuSample(int(ti * 1e9) + 5, quaternion_from_matrix(R), None, None)
        for ti, R in zip(t, R_world_imu, strict=True)
    ]
    enc = [EncoderSample(int(ti * 1e9), speed * ti) for ti in t]
    truth_xy = np.column_stack([radius * np.sin(yaw), radius * (1 - np.cos(yaw))])
    return t, imu, enc, truth_xy, yaw


def test_circle_in_the_map_frame_with_yaw_removed_and_imu_extrinsic() -> None:
    T_base_imu = transform_from_xyz_rpy_deg([0.1, 0.0, 0.05], [180.0, 0.0, 90.0])
    t, imu, enc, truth_xy, yaw = _circle_mission(2.0, 0.2, yaw_offset=1.3, T_base_imu=T_base_imu)
    dr = DeadReckoning(T_base_imu)
    for s_imu, s_enc in zip(imu, enc, strict=True):  # interleaved as a bag would give them
        dr.add_encoder(s_enc)
        dr.add_imu(s_imu)
    traj = dr.trajectory()
    assert len(traj) == len(t)
    np.testing.assert_allclose(traj.positions[0], 0.0, atol=1e-12)
    # midpoint integration of a circle: error ~ (v dt)^2 / R per step, tiny here
    np.testing.assert_allclose(traj.positions[:, :2], truth_xy, atol=2e-4)
    np.testing.assert_allclose(traj.positions[:, 2], 0.0, atol=1e-9)
    np.testing.assert_allclose(
        rpy_from_matrix(traj.T_map_base[-1, :3, :3])[2], np.angle(np.exp(1j * yaw[-1])), atol=1e-4
    )


def test_poses_at_interpolates_between_encoder_samples() -> None:
    _t, imu, enc, truth_xy, _ = _circle_mission(5.0, 0.1, 0.0, np.eye(4), rate_hz=20.0)
    dr = DeadReckoning(np.eye(4))
    for s in imu:
        dr.add_imu(s)
    for s in enc:
        dr.add_encoder(s)
    mid = np.array([(enc[3].t_ns + enc[4].t_ns) // 2])
    p = dr.poses_at(mid)[0, :3, 3]
    np.testing.assert_allclose(p[:2], 0.5 * (truth_xy[3] + truth_xy[4]), atol=1e-5)


def test_encoder_waits_for_imu_then_finish_flushes() -> None:
    dr = DeadReckoning(np.eye(4))
    dr.add_imu(ImuSample(0, np.array([0.0, 0.0, 0.0, 1.0]), None, None))
    dr.add_encoder(EncoderSample(10, 0.0))
    dr.add_encoder(EncoderSample(20, 0.5))
    assert dr.ready_until_ns is None  # IMU has not reached t = 10 ns yet
    dr.finish_imu()
    assert dr.ready_until_ns == 20
    np.testing.assert_allclose(dr.trajectory().positions[-1], [0.5, 0.0, 0.0])


def test_gyro_only_imu_starts_from_gravity() -> None:
    R_true = matrix_from_rpy([0.1, -0.2, 0.0])
    f = R_true.T @ np.array([0.0, 0.0, 9.81])
    np.testing.assert_allclose(gravity_aligned_rotation(f), R_true, atol=1e-12)
    dr = DeadReckoning(np.eye(4))
    for k in range(101):  # yaw rate 0.1 rad/s about base z for 1 s
        dr.add_imu(ImuSample(k * 10_000_000, None, R_true.T @ np.array([0.0, 0.0, 0.1]), f))
    dr.add_encoder(EncoderSample(0, 0.0))
    dr.add_encoder(EncoderSample(1_000_000_000, 1.0))
    T = dr.trajectory().T_map_base
    yaw_change = np.arccos(np.clip((np.trace(T[0, :3, :3].T @ T[1, :3, :3]) - 1) / 2, -1, 1))
    assert yaw_change == pytest.approx(0.1, abs=1e-6)


def test_no_encoder_is_an_estimation_error() -> None:
    with pytest.raises(EstimationError, match="no encoder sample"):
        DeadReckoning(np.eye(4)).trajectory()


def test_gyro_integration_across_conversion_batches_matches_constant_rate() -> None:
    """Constant yaw rate: trapezoidal integration is exact, whatever the batches it is converted in."""
    rate, dt_ns, n = 0.05, 5_000_000, 9001  # 45 s at 200 Hz: more samples than one conversion batch
    f = np.array([0.0, 0.0, 9.81])
    dr = DeadReckoning(np.eye(4))
    for k in range(n):
        dr.add_imu(ImuSample(k * dt_ns, None, np.array([0.0, 0.0, rate]), f))
        if k % 1000 == 0:
            dr.add_encoder(EncoderSample(k * dt_ns, 0.0))
            assert dr.up_in_base(k * dt_ns) == pytest.approx([0.0, 0.0, 1.0], abs=1e-12)
    T = dr.trajectory().T_map_base
    yaw = np.unwrap(np.arctan2(T[:, 1, 0], T[:, 0, 0]))
    np.testing.assert_allclose(yaw, rate * np.arange(len(T)) * 1000 * dt_ns * 1e-9, atol=1e-10)


def _mixed_stream(seed: int) -> list[ImuSample | EncoderSample]:
    """Orientation and gyro-only IMU samples mixed, duplicate times, a backwards encoder time."""
    rng = np.random.default_rng(seed)
    out: list[ImuSample | EncoderSample] = []
    f = np.array([0.3, -0.2, 9.8])
    for k in range(3000):
        t = k * 5_000_000 + int(rng.integers(0, 3))
        if k % 2 == 0:
            q = quaternion_from_matrix(matrix_from_rpy(0.01 * k * np.array([0.1, 0.2, 0.3])))
            gyro_only = (k // 500) % 2 == 1
            out.append(ImuSample(t, None if gyro_only else q, rng.normal(0, 0.1, 3), f))
        else:
            out.append(EncoderSample(t - 12_000_000 * (k % 97 == 1), 0.001 * k))
    return out


def test_results_do_not_depend_on_when_queries_come() -> None:
    """Queries after every message (small batches) and only at the end (large ones) give the same poses."""
    T_base_imu = transform_from_xyz_rpy_deg([0.0, 0.0, 0.0], [10.0, -20.0, 30.0])
    stream = _mixed_stream(3)
    eager, lazy = DeadReckoning(T_base_imu), DeadReckoning(T_base_imu)
    for s in stream:
        for dr in (eager, lazy):
            (dr.add_imu if isinstance(s, ImuSample) else dr.add_encoder)(s)  # type: ignore[arg-type]
        if eager.ready_until_ns is not None:
            eager.poses_at(np.array([eager.ready_until_ns]))
        assert eager.ready_until_ns == lazy.ready_until_ns
    a, b = eager.trajectory(), lazy.trajectory()
    np.testing.assert_array_equal(a.t_ns, b.t_ns)
    np.testing.assert_allclose(a.T_map_base, b.T_map_base, rtol=0, atol=1e-12)
    assert eager.skipped_encoder == lazy.skipped_encoder > 0


def test_quaternion_helpers_agree_with_rotation_matrices() -> None:
    """The closed-form helpers the dead reckoning uses: R(q1 ⊗ q2) = R(q1) R(q2), R(q) as scipy's."""
    rng = np.random.default_rng(11)
    q1, q2 = rng.normal(size=(2, 500, 4))
    q1 /= np.linalg.norm(q1, axis=1, keepdims=True)
    q2 /= np.linalg.norm(q2, axis=1, keepdims=True)
    R1 = matrix_from_unit_quaternions(q1)
    np.testing.assert_allclose(R1, matrix_from_quaternion(q1), rtol=0, atol=1e-15)
    np.testing.assert_allclose(
        matrix_from_unit_quaternions(quaternion_multiply(q1, q2)),
        R1 @ matrix_from_quaternion(q2),
        rtol=0,
        atol=1e-14,
    )
    np.testing.assert_allclose(quaternion_multiply(q1[0], [0.0, 0.0, 0.0, 1.0]), q1[0], atol=1e-16)


def test_zero_orientation_is_an_estimation_error_naming_its_time() -> None:
    dr = DeadReckoning(np.eye(4))
    dr.add_imu(ImuSample(0, np.array([0.0, 0.0, 0.0, 1.0]), None, None))
    dr.add_imu(ImuSample(5_000, np.zeros(4), None, None))
    dr.add_encoder(EncoderSample(1_000, 0.0))
    with pytest.raises(EstimationError, match=r"IMU orientation at 5000 ns is not a rotation"):
        dr.poses_at(np.array([1_000]))


def test_interpolation_near_the_query_equals_interpolation_over_everything() -> None:
    """Positions and distances as np.interp over every encoder sample gives them, also outside."""
    _t, imu, enc, _truth, _ = _circle_mission(3.0, 0.2, 0.4, np.eye(4), rate_hz=50.0)
    dr = DeadReckoning(np.eye(4))
    for s_imu, s_enc in zip(imu, enc, strict=True):
        dr.add_imu(s_imu)
        dr.add_encoder(s_enc)
    traj = dr.trajectory()
    rng = np.random.default_rng(4)
    span = (enc[0].t_ns - 10**9, enc[-1].t_ns + 10**9)
    for size in (1, 3, 40):
        t = np.sort(rng.integers(*span, size=size))
        full = np.column_stack([np.interp(t, traj.t_ns, traj.positions[:, i]) for i in range(3)])
        np.testing.assert_array_equal(dr.poses_at(t)[:, :3, 3], full)
        d = np.interp(t, [s.t_ns for s in enc], [s.distance_m for s in enc])
        np.testing.assert_array_equal(dr.distance_at(t), d)
    assert dr.poses_at(np.array([], dtype=np.int64)).shape == (0, 4, 4)


def test_one_time_distance_is_np_interp_also_within_a_float_step_of_a_sample() -> None:
    """The single-time path equals np.interp bit for bit: at samples, between them, outside,
    and 1 ns before a sample (float64 holds epoch nanoseconds in 256 ns steps, so numpy
    brackets such a time with the next sample)."""
    rng = np.random.default_rng(11)
    t_enc = 1_700_000_000 * 10**9 + np.cumsum(rng.integers(1, 2 * 10**7, 60))
    d_enc = np.cumsum(rng.uniform(0.0, 1e-3, 60))
    dr = DeadReckoning(np.eye(4))
    dr.add_imu(ImuSample(int(t_enc[-1]) + 1, np.array([0.0, 0.0, 0.0, 1.0]), None, None))
    for t, d in zip(t_enc, d_enc, strict=True):
        dr.add_encoder(EncoderSample(int(t), float(d)))
    queries = np.concatenate(
        [t_enc, t_enc - 1, t_enc + 1, rng.integers(t_enc[0] - 10**8, t_enc[-1] + 10**8, 200)]
    )
    got = np.array([dr.distance_at(np.array([q]))[0] for q in queries])
    np.testing.assert_array_equal(got, np.interp(queries, t_enc, d_enc))
    assert any(float(q) == float(t) for q, t in zip(t_enc - 1, t_enc, strict=True))
