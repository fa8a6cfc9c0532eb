"""Written missions: read back by pipeslam's readers in every format, reproducible, CLI errors."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from sim_helpers import scenario

from pipeslam.cli.app import main
from pipeslam.errors import ConfigError
from pipeslam.io import open_mission
from pipeslam.io.tum import read_tum
from pipeslam.sim import load_scenario, scenario_names, simulate_mission, write_simulation
from pipeslam.types import Role

SHORT = ["robot.travel_m=0.12", "robot.standstill_s=0.2", "robot.ramp_s=0.3", "robot.stops=[]",
         "encoder.slips=[]", "lidar.points_per_second=3000", "ring.n_angles=90", "imu.rate_hz=100"]


def _counts(sim) -> Counter:
    return Counter(m.role for m in sim.messages())


SCENARIOS = ["lab", "pirate", "sewer", "long", "demo", "clean"]
CASES = [(n, f) for n in SCENARIOS for f in ("ros1", "ros2", "mcap", "logs")
         if f != "logs" or load_scenario(n).sensor == "ring"]


@pytest.mark.parametrize(("name", "fmt"), CASES)
def test_every_scenario_reads_back(name: str, fmt: str, tmp_path: Path) -> None:
    sc = load_scenario(name, SHORT)
    expected = _counts(simulate_mission(sc, seed=1))
    out = write_simulation(sc, tmp_path / name, seed=1, fmt=fmt)
    with open_mission(out) as mission:
        roles = {s.role: s.count for s in mission.streams if s.role is not Role.UNUSED}
        got = Counter(m.role for m in mission.messages(set(roles)))
    sensor = Role.LIDAR if sc.sensor == "lidar" else Role.RING
    assert set(roles) == {sensor, Role.IMU, Role.ENCODER}
    assert got == expected
    truth = json.loads((out / "truth.json").read_text())
    assert truth["format"] == fmt and truth["sensor"] == sc.sensor
    traj = read_tum(out / "truth.tum")
    assert len(traj) == expected[sensor]


@pytest.mark.parametrize("fmt", ["ros1", "ros2", "mcap", "logs"])
def test_ring_mission_in_every_format_keeps_the_radii(fmt: str, tmp_path: Path) -> None:
    sc = load_scenario("pirate", SHORT)
    sim = simulate_mission(sc, seed=2)
    rings = [m.record for m in sim.messages() if m.role is Role.RING]
    out = write_simulation(sc, tmp_path, seed=2, fmt=fmt)
    with open_mission(out) as mission:
        back = [m.record for m in mission.messages({Role.RING})]
    assert len(back) == len(rings)
    for a, b in zip(rings, back, strict=True):
        assert a.t_ns == b.t_ns or (fmt == "logs" and abs(a.t_ns - b.t_ns) < 1000)
        np.testing.assert_array_equal(np.isnan(a.radii_px), np.isnan(b.radii_px))
        np.testing.assert_allclose(a.radii_px, b.radii_px, atol=1e-3, equal_nan=True)


def test_same_seed_same_files_other_seed_other_noise(tmp_path: Path) -> None:
    sc = scenario(lidar={"points_per_second": 4000.0})
    a = write_simulation(sc, tmp_path / "a", seed=7, fmt="ros1")
    b = write_simulation(sc, tmp_path / "b", seed=7, fmt="ros1")
    c = write_simulation(sc, tmp_path / "c", seed=8, fmt="ros1")
    for name in ("mission.bag", "mission.yaml", "truth.tum", "truth.json"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    assert (a / "mission.bag").read_bytes() != (c / "mission.bag").read_bytes()
    # same pipe and motion (geometry has its own seed), different noise
    assert (a / "truth.tum").read_bytes() == (c / "truth.tum").read_bytes()


def test_lidar_scenario_refuses_the_log_format(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="--format logs: scenario 'lab' has a LiDAR"):
        write_simulation(load_scenario("lab", SHORT), tmp_path, seed=1, fmt="logs")


def test_scenario_errors_name_the_key(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"lab.yaml with --set: robot.sped_mps: unknown key"):
        load_scenario("lab", ["robot.sped_mps=0.2"])
    with pytest.raises(ConfigError, match=r"scenario 'nowhere': not a file and not one of .*lab"):
        load_scenario("nowhere")
    with pytest.raises(ConfigError, match=r"--seed -1 / pipe.seed 0: seeds must be 0 or more"):
        simulate_mission(load_scenario("lab"), seed=-1)
    assert {"lab", "pirate", "sewer", "long", "demo", "clean"} <= set(scenario_names())


def test_length_override_resizes_the_pipe() -> None:
    for length in (10.0, 100.0):
        sc = load_scenario("long", [f"length_m={length}"])
        sim = simulate_mission(sc, seed=1)
        assert abs(sim.pipe.length_m - length) < 1e-9
        assert all(a["chainage_m"] <= length for a in sim.truth["anomalies"])


def test_cli_simulate_writes_the_folder_and_maps_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    args = ["simulate", "pirate", "--out", str(tmp_path / "m"), "--seed", "3", "--format", "logs"]
    for text in SHORT:
        args += ["--set", text]
    assert main(args) == 0
    assert {p.name for p in (tmp_path / "m").iterdir()} == {"mission", "mission.yaml", "truth.tum", "truth.json"}
    assert main(["simulate", "lab", "--out", str(tmp_path / "x"), "--format", "logs"]) == 2
    assert "has a LiDAR" in capsys.readouterr().err


def test_pointcloud2_and_jointstate_round_trip(tmp_path: Path) -> None:
    sc = scenario(lidar={"points_per_second": 3000.0, "msgtype": "sensor_msgs/msg/PointCloud2"},
                  encoder={"msgtype": "sensor_msgs/msg/JointState", "wheel_radius_m": 0.04})
    sim = simulate_mission(sc, seed=3)
    scans = [m.record for m in sim.messages() if m.role is Role.LIDAR]
    enc = np.array([m.record.distance_m for m in sim.messages() if m.role is Role.ENCODER])
    out = write_simulation(sc, tmp_path, seed=3, fmt="ros2")
    with open_mission(out) as mission:
        kinds = {s.role: s.msgtype for s in mission.streams}
        back = list(mission.messages({Role.LIDAR, Role.ENCODER}))
    assert kinds[Role.LIDAR] == "sensor_msgs/msg/PointCloud2"
    assert kinds[Role.ENCODER] == "sensor_msgs/msg/JointState"
    back_scans = [m.record for m in back if m.role is Role.LIDAR]
    back_enc = np.array([m.record.distance_m for m in back if m.role is Role.ENCODER])
    np.testing.assert_allclose(back_enc, enc, atol=1e-9)
    for a, b in zip(scans, back_scans, strict=True):
        np.testing.assert_allclose(b.points, a.points, atol=1e-6)
        np.testing.assert_array_equal(b.point_offset_ns, a.point_offset_ns)
        np.testing.assert_array_equal(b.tag, a.tag)
