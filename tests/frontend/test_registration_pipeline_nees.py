"""The registration's information inside the pipeline: the front end fed by the mission's own dead reckoning.

A keyframe is built with the dead-reckoned poses and expressed in the frame
of the one at its time, so the prediction's error there passes into the
registered pose whatever the point count (``reference_covariance``); without
that term this mission's NEES/6 was about 100-300 (information 100x too
strong), with the true motion as prediction about 2.
"""

from __future__ import annotations

import itertools

import numpy as np

from pipeslam.config import load_config
from pipeslam.frontend.lidar import LidarFrontend
from pipeslam.geometry import invert, so3_log
from pipeslam.sim import load_scenario, simulate_mission
from pipeslam.types import LidarScan


def test_registration_errors_match_the_information_on_a_short_lab_mission(replay_sensors):
    sim = simulate_mission(load_scenario("lab", ["robot.travel_m=0.7"]), seed=52)
    config = load_config(base=sim.mission_config)
    records, dead_reckoning = replay_sensors(sim, config)
    frontend = LidarFrontend(config)
    scans = [r for r in records if isinstance(r, LidarScan)]
    keyframes = [
        kf for s in scans if (kf := frontend.add_scan(s, dead_reckoning.poses_at)) is not None
    ]
    z2 = []
    for prev, kf in itertools.pairwise(keyframes):
        assert kf.registration is not None
        truth = sim.truth_pose(np.array([prev.t_ns, kf.t_ns]))
        err = invert(invert(truth[0]) @ truth[1]) @ kf.registration.T_target_source
        xi = np.concatenate([so3_log(err[:3, :3]), err[:3, 3]])
        values, vectors = np.linalg.eigh(kf.registration.information)
        z2.append((vectors.T @ xi) ** 2 * values)  # squared error in claimed sigmas, weakest first
    z2 = np.array(z2)
    assert len(z2) >= 6
    # the pipe's slide and roll hold almost nothing; the four observed directions, each 1 if honest
    # (chi-square over 4 x >= 6 terms; the information without the prediction's error gave ~100)
    assert 0.3 <= z2[:, 2:].mean() <= 3.0, z2.round(2)
    assert z2.sum(axis=1).mean() / 6.0 <= 2.5, z2.sum(axis=1).round(1)
