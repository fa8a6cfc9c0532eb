"""The LiDAR baselines on the start of the simulator's ``lab`` mission (truth from the simulator)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.spatial import cKDTree

from pipeslam.baselines import run_kiss_icp, run_two_step
from pipeslam.config import load_config
from pipeslam.geometry import rpy_from_matrix
from pipeslam.types import Role

sim_module = pytest.importorskip("pipeslam.sim")
N_SCANS = 12


@pytest.fixture(scope="module")
def lab():
    sim = sim_module.simulate_mission(sim_module.load_scenario("lab"), seed=1)
    lidar = (m.record for m in sim.messages() if m.role == Role.LIDAR)
    scans = list(itertools.islice(lidar, N_SCANS))
    return sim, scans, load_config(base=sim.mission_config)


def _wall_distance(sim, points_map):
    """Distance of map points from the true pipe axis (the centerline polyline, map frame)."""
    centre = np.asarray(sim.truth["centerline"]["xyz"], dtype=float)
    fine = np.vstack([np.linspace(a, b, 20, endpoint=False) for a, b in itertools.pairwise(centre)])
    dist, _ = cKDTree(fine).query(points_map)
    return dist


def test_kiss_icp_on_lab_maps_the_wall_but_drifts_where_a_pipe_is_blind(lab):
    sim, scans, config = lab
    radius = 0.5 * sim.truth["diameter_m"]
    products = run_kiss_icp(scans, config, T_map_base0=sim.truth_pose(np.array([scans[0].t_ns]))[0])
    assert len(products.trajectory) == N_SCANS
    on_wall = np.abs(_wall_distance(sim, products.points_map) - radius)
    assert np.median(on_wall) < 0.005
    truth = sim.truth_pose(products.trajectory.t_ns)
    est_rpy = np.degrees(rpy_from_matrix(products.trajectory.T_map_base[:, :3, :3]))
    true_rpy = np.degrees(rpy_from_matrix(truth[:, :3, :3]))
    assert np.abs(est_rpy[:, 1:] - true_rpy[:, 1:]).max() < 1.0  # pitch, yaw: seen by the wall
    # the robot stands still for the first second: what KISS-ICP reports there is drift
    # along and about the pipe axis, the directions a straight pipe does not constrain
    axial_drift = np.abs(products.trajectory.positions[:, 0] - truth[:, 0, 3]).max()
    roll_drift = np.abs(est_rpy[:, 0] - true_rpy[:, 0]).max()
    assert axial_drift > 0.02 or roll_drift > 2.0


def test_two_step_on_lab_with_a_true_encoder(lab):
    sim, scans, config = lab
    radius = 0.5 * sim.truth["diameter_m"]
    products = run_two_step(scans, sim.truth_pose, config)
    assert len(products.trajectory) == N_SCANS
    err = products.trajectory.positions - sim.truth_pose(products.trajectory.t_ns)[:, :3, 3]
    # seeded by the true (standstill) motion, each second pass slides about a millimetre along
    # the axis, the direction a straight pipe leaves free: scan-to-scan ICP in a pipe, as written
    assert np.abs(np.diff(err[:, 0])).max() < 0.003
    assert np.abs(err[:, 0]).max() < 0.02
    on_wall = np.abs(_wall_distance(sim, products.points_map) - radius)
    assert np.median(on_wall) < 0.005
