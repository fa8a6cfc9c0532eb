"""Both LiDAR baselines on short simulated missions, a laser-ring one and a LiDAR one, scored by eval.

Each runs as ``pipeslam run --method`` runs it (dead reckoning from the
mission's own encoder and IMU), writes the run files, and ``evaluate_run``
scores them against the simulator's truth.  Both missions are straight pipe:
ICP sees the wall but not the travel along it, so the baselines' along-track
error must dwarf their cross-track error and the net travel must be far
off (the encoder's is within 1 %), while their maps stay on the wall.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.spatial import cKDTree

from pipeslam.analysis import analyze
from pipeslam.baselines import level_first_pose, ring_scans, run_kiss_icp, run_two_step, scan_source
from pipeslam.config import load_config
from pipeslam.errors import ConfigError, InputError
from pipeslam.evaluation import evaluate_run
from pipeslam.frontend.ring import RingFrontend
from pipeslam.io.atomic import write_json
from pipeslam.io.tum import write_tum
from pipeslam.report import write_run_outputs

sim_module = pytest.importorskip("pipeslam.sim")
SHORT = ["robot.stops=[]", "robot.standstill_s=0.3", "robot.speed_mps=0.1", "robot.ramp_s=0.5"]
#: a ring rig, and a LiDAR thinned to 20k points/s, each in straight pipe with no end in view
OVERRIDES = {
    "pirate": ["robot.travel_m=0.3"],
    "clean": ["robot.travel_m=0.2", "lidar.points_per_second=20000"],
}


def _simulate(name, tmp_path_factory, replay):
    """A short straight mission: the simulation, its sensor records, dead reckoning, truth folder."""
    scenario = sim_module.load_scenario(name, [*SHORT, *OVERRIDES[name]])
    sim = sim_module.simulate_mission(scenario, seed=7)
    config = load_config(base=sim.mission_config)
    records, dead_reckoning = replay(sim, config)
    truth_dir = tmp_path_factory.mktemp(f"{name}-truth")
    write_tum(truth_dir / "truth.tum", sim.truth_trajectory)
    write_json(truth_dir / "truth.json", sim.truth)
    return sim, config, records, dead_reckoning, truth_dir


@pytest.fixture(scope="module")
def ring_mission(tmp_path_factory, replay_sensors):
    return _simulate("pirate", tmp_path_factory, replay_sensors)


@pytest.fixture(scope="module")
def lidar_mission(tmp_path_factory, replay_sensors):
    return _simulate("clean", tmp_path_factory, replay_sensors)


@pytest.fixture(params=["ring_mission", "lidar_mission"])
def mission(request):
    return request.getfixturevalue(request.param)


def _wall_distance(sim, points_map):
    """Distance of map points from the true pipe axis (the centreline polyline, map frame)."""
    centre = np.asarray(sim.truth["centerline"]["xyz"], dtype=float)
    fine = np.vstack([np.linspace(a, b, 20, endpoint=False) for a, b in itertools.pairwise(centre)])
    return cKDTree(fine).query(points_map)[0]


@pytest.mark.parametrize("method", ["kiss-icp", "two-step"])
def test_baseline_outputs_score_as_blind_along_the_pipe(mission, method, tmp_path):
    sim, config, records, dead_reckoning, truth_dir = mission
    if method == "kiss-icp":
        first = dead_reckoning.poses_at(np.array([records[0].t_ns]))[0]
        products = run_kiss_icp(
            records, config, T_map_base0=level_first_pose(first), poses_at=dead_reckoning.poses_at
        )
    else:
        products = run_two_step(records, dead_reckoning.poses_at, config)
    assert products.sensor == sim.truth["sensor"]
    write_run_outputs(tmp_path, products, analyze(products, config), config)
    scores = evaluate_run(tmp_path, truth_dir)

    traj = scores["trajectory"]
    assert traj["matched_poses"] == len(products.trajectory) > 5
    ape = traj["ape_unaligned"]
    # the travel is what ICP cannot see in a straight pipe (the encoder's scale error is < 1 %)
    pos = products.trajectory.positions
    true_pos = sim.truth_pose(products.trajectory.t_ns)[:, :3, 3]
    travel, true_travel = (
        np.linalg.norm(pos[-1] - pos[0]),
        np.linalg.norm(true_pos[-1] - true_pos[0]),
    )
    assert abs(travel - true_travel) > 0.25 * true_travel
    assert ape["along_track_rmse_m"] > 0.1 * sim.truth["distance_m"]
    assert ape["along_track_rmse_m"] > 3.0 * ape["cross_track_rmse_m"]
    # ...while the map still lies on the wall (to the sensor's noise)
    radius = 0.5 * sim.truth["diameter_m"]
    assert np.median(np.abs(_wall_distance(sim, products.points_map) - radius)) < 0.02 * radius
    assert np.isfinite(scores["diameter"]["error_m"])  # scored (its size: see the README table)


def test_ring_scans_stack_frames_onto_the_true_wall(ring_mission):
    sim, config, records, _, _ = ring_mission
    frontend = RingFrontend(config)
    kept = [m.t_ns for m in map(frontend.process, records) if m is not None and len(m.points_ring)]
    scans = list(ring_scans(records, sim.truth_pose, config, frames_per_scan=6, stride=4))
    # a scan at the 6th processed frame, then every 4th, then one for the leftover frames
    expected = kept[5::4] + ([kept[-1]] if (len(kept) - 6) % 4 else [])
    assert [s.t_ns for s in scans] == expected
    for scan in scans:
        assert scan.point_offset_ns.max() == 0 and scan.point_offset_ns.min() < 0
    # placed with the true motion, the stacked points lie on the true wall (noise: tenths of a mm)
    T_map_ring = (
        sim.truth_pose(np.array([s.t_ns for s in scans])) @ config.ring.extrinsic.T_base_sensor
    )
    points_map = np.vstack(
        [s.points @ T[:3, :3].T + T[:3, 3] for s, T in zip(scans, T_map_ring, strict=True)]
    )
    radius = 0.5 * sim.truth["diameter_m"]
    assert np.median(np.abs(_wall_distance(sim, points_map) - radius)) < 3e-4


def test_ring_inputs_name_their_errors(ring_mission):
    _, config, records, dead_reckoning, _ = ring_mission
    with pytest.raises(InputError, match="needs the encoder \\+ IMU poses"):
        scan_source(records, config)
    with pytest.raises(ConfigError, match="frames_per_scan 4, stride 5"):
        next(ring_scans(records, dead_reckoning.poses_at, config, frames_per_scan=4, stride=5))


@pytest.mark.parametrize("method", ["kiss-icp", "two-step"])
def test_run_mission_dispatches_ring_missions_to_the_baselines(method, tmp_path):
    """``pipeslam run --method kiss-icp|two-step`` on a ring bag: the rings are stacked into scans."""
    from pipeslam.pipeline import resolve_config, run_mission

    # 0.5 m of travel: over less, two-step's map collapses along the pipe and the analysis has no axis
    scenario = sim_module.load_scenario("pirate", [*SHORT, "robot.travel_m=0.5"])
    mission = sim_module.write_simulation(scenario, tmp_path / "mission", seed=9)
    products = run_mission(mission, resolve_config(mission), tmp_path / "run", method=method)
    assert products.sensor == "ring"
    assert (tmp_path / "run" / "trajectory.tum").is_file()
    scores = evaluate_run(tmp_path / "run", mission)
    assert scores["trajectory"]["matched_poses"] == len(products.trajectory) > 5
