"""The accelerometer's gravity factors hold the tilt where the IMU's orientation output drifts."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from pipeslam.estimation.slam import PipeSlam
from pipeslam.io.mission import open_mission
from pipeslam.io.tum import read_tum
from pipeslam.pipeline import estimate, resolve_config
from pipeslam.sim import load_scenario, write_simulation
from pipeslam.types import ImuSample, Role


@pytest.fixture(scope="module")
def drifting_ahrs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """2 m of the ring rig at 0.1 m/s whose AHRS tilt drifts 1°/min (a trend and a walk), seed 31."""
    overrides = ["robot.travel_m=2.0", "robot.speed_mps=0.1", "robot.stops=[]", "imu.drift_rp_deg_per_min=1.0"]
    root = tmp_path_factory.mktemp("drifting_ahrs")
    return write_simulation(load_scenario("pirate", overrides), root / "mission", seed=31)


def _tilt_error_deg(mission: Path, overrides: tuple[str, ...]) -> np.ndarray:
    """Angle (deg) between estimated and true up, per keyframe."""
    products = estimate(mission, resolve_config(mission, overrides=overrides))
    truth = read_tum(mission / "truth.tum")
    traj = products.trajectory
    i = np.clip(np.searchsorted(truth.t_ns, traj.t_ns), 0, len(truth) - 1)
    up_est = traj.T_map_base[:, 2, :3]  # R_map_baseᵀ ẑ
    up_true = truth.T_map_base[i, 2, :3]
    return np.degrees(np.arccos(np.clip(np.sum(up_est * up_true, axis=1), -1.0, 1.0)))


def test_accelerometer_removes_the_orientation_drift(drifting_ahrs: Path) -> None:
    drift = np.asarray(json.loads((drifting_ahrs / "truth.json").read_text())["imu"]["final_drift_rpy_deg"])
    tilt_drift = float(np.hypot(drift[0], drift[1]))
    assert tilt_drift > 1.0  # the scenario drifts enough to tell the two apart
    without = _tilt_error_deg(drifting_ahrs, ("estimator.accel_gravity=false",))
    # the drift the user states for the IMU (estimator.attitude_drift_deg_per_min) lets the accelerometer take over
    with_accel = _tilt_error_deg(drifting_ahrs, ("estimator.attitude_drift_deg_per_min=1.0",))
    last = slice(-10, None)  # where the drift is largest
    assert without[last].mean() > 0.5 * tilt_drift  # the orientation output alone follows its drift
    assert with_accel[last].mean() < 0.3 * tilt_drift
    assert with_accel[last].mean() < 0.4  # degrees: the accelerometer's noise and bias, not the drift


def test_an_accelerometer_logged_in_g_is_dropped_and_said(ring_straight: Path) -> None:
    """linear_acceleration in g instead of m/s²: no gravity factor from it, and a note that says why."""
    config = resolve_config(ring_straight)
    slam = PipeSlam(config, "batch", "ring")
    with open_mission(ring_straight, config) as mission:
        for msg in mission.messages({Role.IMU, Role.ENCODER, Role.RING}):
            record = msg.record
            if isinstance(record, ImuSample) and record.linear_acceleration is not None:
                record = replace(record, linear_acceleration=record.linear_acceleration / 9.80665)
                msg = replace(msg, record=record)
            slam.feed(msg)
    products = slam.finish()
    (note,) = [n for n in products.notes if "1 g" in n]
    assert note.split()[0] == str(len(products.trajectory.t_ns))  # every keyframe's mean was refused
