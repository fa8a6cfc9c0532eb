"""The odometry baseline's map: one voxel grid, bounded by the wall, not by the number of scans."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.spatial import cKDTree

from pipeslam.config import load_config
from pipeslam.estimation.odometry_map import dead_reckoned_map

sim_module = pytest.importorskip("pipeslam.sim")

#: 0.2 m of straight travel without stops (the scenario's own extrinsics and noise): a ring
#: rig, and a LiDAR thinned to 20k points/s
SHORT = ["robot.stops=[]", "robot.standstill_s=0.3", "robot.speed_mps=0.1", "robot.ramp_s=0.5"]
OVERRIDES = {
    "pirate": ["robot.travel_m=0.2"],
    "clean": ["robot.travel_m=0.2", "lidar.points_per_second=20000"],
}


@pytest.fixture(scope="module", params=sorted(OVERRIDES))
def mission(request, replay_sensors):
    name = request.param
    sim = sim_module.simulate_mission(
        sim_module.load_scenario(name, [*SHORT, *OVERRIDES[name]]), seed=3
    )
    config = load_config(base=sim.mission_config)
    records, dead_reckoning = replay_sensors(sim, config)
    return sim, config, records, dead_reckoning


def test_the_map_is_one_point_per_voxel_however_often_the_wall_is_seen(mission):
    sim, config, records, dead_reckoning = mission
    t_pose = dead_reckoning.trajectory().t_ns
    points, index = dead_reckoned_map(records, dead_reckoning, config, t_pose)
    twice, _ = dead_reckoned_map(
        [r for r in records for _ in (0, 1)], dead_reckoning, config, t_pose
    )
    assert len(points) == len(index) > 1000
    assert len(twice) == len(points)  # every scan or ring seen again adds no point
    voxel = config.estimator.map_voxel_m
    keys = np.floor(points / voxel).astype(np.int64)
    assert len(np.unique(keys, axis=0)) == len(points)  # one point per voxel
    assert index.min() >= 0 and index.max() < len(t_pose)
    # on the wall: distance to the true axis (the truth's centreline polyline, map frame)
    centre = np.asarray(sim.truth["centerline"]["xyz"], dtype=float)
    fine = np.vstack([np.linspace(a, b, 20, endpoint=False) for a, b in itertools.pairwise(centre)])
    radius = 0.5 * sim.truth["diameter_m"]
    assert np.median(np.abs(cKDTree(fine).query(points)[0] - radius)) < 0.02 * radius
