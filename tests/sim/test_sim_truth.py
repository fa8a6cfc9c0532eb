"""Truth and proprioception: map frame, chainage, encoder scale/slips/ticks, IMU at standstill."""

from __future__ import annotations

import numpy as np
from sim_helpers import scenario

from pipeslam.config import load_config
from pipeslam.geometry import matrix_from_quaternion, rpy_from_matrix
from pipeslam.sim.inertial import GRAVITY
from pipeslam.sim.mission import simulate_mission
from pipeslam.types import Role


def _bend_scenario():
    return scenario(
        pipe={"diameter_m": 0.3, "pieces": [
            {"kind": "straight", "length_m": 1.5},
            {"kind": "bend", "angle_deg": 45, "radius_m": 1.0, "direction_clock_deg": 270},
            {"kind": "straight", "length_m": 1.5}],
            "anomalies": [{"kind": "dent", "station_m": 1.0, "clock_deg": 45, "depth_m": 0.01, "length_m": 0.1}]},
        robot={"start_m": 0.4, "travel_m": 2.6, "speed_mps": 0.3, "ramp_s": 0.5, "standstill_s": 1.0,
               "skew_yaw_deg": 3.0, "roll_deg": 2.0, "base_height_m": 0.05},
    )


def test_map_frame_and_chainage_follow_the_conventions() -> None:
    sim = simulate_mission(_bend_scenario(), seed=1)
    traj, truth = sim.truth_trajectory, sim.truth
    T0 = traj.T_map_base[0]
    np.testing.assert_allclose(T0[:3, 3], 0.0, atol=1e-12)
    assert abs(rpy_from_matrix(T0[:3, :3])[2]) < 1e-12  # yaw 0 in the map frame
    line = np.asarray(truth["centerline"]["xyz"])
    chain = np.asarray(truth["centerline"]["chainage_m"])
    np.testing.assert_allclose(np.diff(chain)[:-1], 0.05, atol=1e-9)
    assert 0 < np.diff(chain)[-1] <= 0.05 + 1e-9
    # chainage 0 is the axis point nearest the first pose (the base rides below the axis)
    nearest = chain[np.argmin(np.linalg.norm(line - T0[:3, 3], axis=1))]
    assert abs(nearest) <= 0.025
    # the 45° bend to the left: the pipe's heading changes by +45° in the map frame
    head = np.diff(line[[-2, -1, 0, 1]], axis=0)
    yaw_end = np.degrees(np.arctan2(head[0, 1], head[0, 0]))
    yaw_start = np.degrees(np.arctan2(head[2, 1], head[2, 0]))
    assert abs(yaw_end - yaw_start - 45.0) < 1e-6
    kinds = {a["kind"]: a for a in truth["anomalies"]}
    assert abs(kinds["dent"]["chainage_m"] - 0.6) < 1e-12
    assert abs(kinds["bend"]["length_m"] - np.radians(45)) < 1e-12
    assert truth["pieces"][1]["kind"] == "bend" and truth["pieces"][1]["bend_angle_deg"] == 45
    # the truth trajectory ends at the travelled chainage
    end = traj.T_map_base[-1, :3, 3]
    k = np.argmin(np.linalg.norm(line - end, axis=1))
    assert abs(chain[k] - truth["chainage_end_m"]) < 0.03


def test_mission_yaml_is_a_valid_config_with_the_nominal_calibration() -> None:
    sim = simulate_mission(_bend_scenario(), seed=1)
    config = load_config(base=sim.mission_config)
    assert config.lidar.extrinsic.xyz == tuple(sim.scenario.lidar.extrinsic.xyz)
    assert config.encoder.ticks_per_m == sim.scenario.encoder.ticks_per_m
    assert sim.scenario.lidar.blind_m <= config.lidar.min_range_m < 0.15 / np.sin(np.radians(35.2))
    assert "range_noise_m" not in str(sim.mission_config)


def test_encoder_counts_scale_error_quantisation_and_slip() -> None:
    sc = scenario(encoder={"ticks_per_m": 1000.0, "scale_error": 0.01,
                           "slips": [{"station_m": 0.45, "slip_m": 0.15, "duration_s": 0.5}]},
                  robot={"start_m": 0.3, "travel_m": 0.4, "speed_mps": 0.2, "ramp_s": 0.5, "standstill_s": 0.5},
                  lidar={"points_per_second": 2000.0})
    sim = simulate_mission(sc, seed=2)
    enc = [m.record for m in sim.messages() if m.role is Role.ENCODER]
    dist = np.array([e.distance_m for e in enc])
    assert np.all(np.diff(dist) >= 0)
    np.testing.assert_allclose(dist * 1000.0, np.round(dist * 1000.0), atol=1e-9)  # whole ticks
    expected = 1.01 * (sim.truth["distance_m"] + 0.15)
    assert abs(dist[-1] - expected) <= 1e-3 + 1e-9
    (slip,) = sim.truth["slips"]
    assert slip["slip_m"] == 0.15 and abs(slip["t_end_s"] - slip["t_start_s"] - 0.5) < 1e-9
    start_s = sim.start_ns * 1e-9
    t_slip = slip["t_start_s"] - start_s
    assert abs(float(sim.motion.station(np.array([t_slip]))[0]) - 0.45) < 0.01


def test_imu_at_standstill_measures_gravity_and_bias() -> None:
    sc = scenario(robot={"start_m": 0.3, "travel_m": 0.1, "speed_mps": 0.1, "ramp_s": 0.5, "standstill_s": 2.0,
                         "roll_deg": 4.0},
                  imu={"rate_hz": 200.0, "extrinsic": {"xyz": [0.0, 0.0, 0.0], "rpy_deg": [0.0, 0.0, 90.0]}},
                  lidar={"points_per_second": 2000.0})
    sim = simulate_mission(sc, seed=5)
    still = [m.record for m in sim.messages() if m.role is Role.IMU and m.t_ns < sim.start_ns + 1_900_000_000]
    acc = np.array([s.linear_acceleration for s in still])
    gyro = np.array([s.angular_velocity for s in still])
    R_W_imu = (sim.motion.pose(np.zeros(1)) @ sim.imu.T_base_imu)[0, :3, :3]
    f_true = R_W_imu.T @ [0.0, 0.0, GRAVITY]
    n = len(still)
    acc_tol = 4 * sc.imu.accel_noise * np.sqrt(sc.imu.rate_hz) / np.sqrt(n)
    gyro_tol = 4 * sc.imu.gyro_noise * np.sqrt(sc.imu.rate_hz) / np.sqrt(n)
    np.testing.assert_allclose(acc.mean(axis=0), f_true + sim.imu.accel_bias, atol=acc_tol)
    np.testing.assert_allclose(gyro.mean(axis=0), sim.imu.gyro_bias, atol=gyro_tol)
    # the reported orientation: gravity-aligned (roll/pitch match up to drift and noise), yaw arbitrary
    R_rep = matrix_from_quaternion(still[0].orientation_xyzw)
    tilt_true = R_W_imu.T @ [0, 0, 1]
    tilt_rep = R_rep.T @ [0, 0, 1]
    assert np.degrees(np.arccos(np.clip(tilt_true @ tilt_rep, -1, 1))) < 0.2


def test_calibration_error_is_in_the_truth_not_in_mission_yaml() -> None:
    sc = scenario(lidar={"points_per_second": 5000.0, "range_noise_m": 0.0, "short_noise_m": 0.0,
                         "outlier_tagged": 0.0, "outlier_untagged": 0.0, "mixed_pixel_jump": 10.0,
                         "extrinsic": {"xyz": [0.1, 0.0, 0.08], "rpy_deg": [0.0, 0.0, 0.0]},
                         "extrinsic_error": {"xyz": [0.004, -0.003, 0.002], "rpy_deg": [0.3, -0.5, 0.4]}})
    sim = simulate_mission(sc, seed=1)
    assert sim.mission_config["lidar"]["extrinsic"]["xyz"] == [0.1, 0.0, 0.08]
    true = sim.truth["extrinsics"]["lidar"]
    np.testing.assert_allclose(true["xyz"], [0.104, -0.003, 0.082], atol=1e-12)
    np.testing.assert_allclose(true["rpy_deg"], [0.3, -0.5, 0.4], atol=1e-9)
    scan = next(m.record for m in sim.messages() if m.role is Role.LIDAR)
    t = (scan.t_ns + scan.point_offset_ns - sim.start_ns) * 1e-9
    T_base = sim.motion.pose(t)
    for T_base_lidar, on_wall in ((sim.T_base_sensor, True), (sc.lidar.extrinsic.T_base_sensor, False)):
        T = T_base @ T_base_lidar
        p = np.einsum("nij,nj->ni", T[:, :3, :3], scan.points) + T[:, :3, 3]
        err = np.abs(np.hypot(p[:, 1], p[:, 2]) - 0.15).max()
        assert (err < 1e-6) == on_wall


def test_base_rides_below_the_axis_and_rolls_about_it() -> None:
    sc = scenario(robot={"start_m": 0.3, "travel_m": 1.0, "speed_mps": 0.3, "ramp_s": 0.5, "standstill_s": 0.5,
                         "base_height_m": 0.04, "roll_deg": 5.0, "roll_amplitude_deg": 0.0, "wobble_m": 0.0,
                         "wobble_deg": 0.0, "skew_yaw_deg": 0.0, "skew_pitch_deg": 0.0},
                  lidar={"points_per_second": 2000.0})
    sim = simulate_mission(sc, seed=1)
    t = np.linspace(0.0, sim.motion.duration_s, 50)
    T = sim.motion.pose(t)
    p = T[:, :3, 3]
    np.testing.assert_allclose(np.hypot(p[:, 1], p[:, 2]), 0.15 - 0.04, atol=1e-12)
    # rolled 5° about the axis: the base sits 5° off the bottom and its z axis points at the axis
    np.testing.assert_allclose(np.degrees(np.arctan2(p[:, 1], -p[:, 2])), 5.0, atol=1e-9)
    to_axis = -np.stack([np.zeros(50), p[:, 1], p[:, 2]], axis=1) / np.hypot(p[:, 1], p[:, 2])[:, None]
    np.testing.assert_allclose(np.einsum("nij,ni->nj", T[:, :3, :3], to_axis)[:, 2], 1.0, atol=1e-12)
    # standing still at the start: identical poses
    still = sim.motion.pose(np.array([0.0, 0.25, 0.49]))
    np.testing.assert_allclose(still - still[0], 0.0, atol=1e-15)


def test_stamps_as_drivers_write_them() -> None:
    lidar = simulate_mission(scenario(lidar={"points_per_second": 2000.0}), seed=1)
    ring = simulate_mission(scenario("ring", ring={"jitter_ms": 2.0, "rate_hz": 15.0, "n_angles": 60},
                                     robot={"start_m": 0.3, "travel_m": 1.0, "speed_mps": 0.2, "ramp_s": 0.5,
                                            "standstill_s": 0.5}), seed=1)
    streams = {}
    for name, sim in (("lidar", lidar), ("ring", ring)):
        messages = list(sim.messages())
        stamps = np.array([m.t_ns for m in messages])
        assert np.all(np.diff(stamps) >= 0)
        by_role = {role: np.array([m.t_ns for m in messages if m.role is role]) for role in Role}
        np.testing.assert_array_equal(np.diff(by_role[Role.IMU]), 5_000_000)  # 200 Hz
        frames = by_role[Role.LIDAR if name == "lidar" else Role.RING]
        assert sim.truth_trajectory.t_ns.tolist() == sorted(set(frames.tolist()))
        streams[name] = frames
    np.testing.assert_array_equal(np.diff(streams["lidar"]), 100_000_000)  # frame starts at 10 Hz
    ring_t = streams["ring"] * 1e-9
    jitter = ring_t - ring_t[0] - np.arange(len(ring_t)) / 15.0
    assert abs(np.std(jitter) - 0.002) < 0.0006
