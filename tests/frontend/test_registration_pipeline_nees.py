"""The registration's information inside the pipeline: the front end fed by the mission's own dead reckoning.

A keyframe is built with the dead-reckoned poses and expressed in the frame
of the one at its time, so the prediction's error there passes into the
registered pose whatever the point count (``reference_covariance``); without
that term this mission's NEES/6 was about 100-300 (information 100x too
strong), with the true motion as prediction about 2.
"""

from __future__ import annotations

from pipeslam.config import load_config
from pipeslam.frontend.lidar import LidarFrontend
from pipeslam.sim import load_scenario, simulate_mission
from pipeslam.sim.replay import errors_in_claimed_sigmas, registration_errors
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
    assert all(kf.registration is not None for kf in keyframes[1:])
    errors, informations, _ = registration_errors(keyframes, sim.truth_pose)
    # squared error in claimed sigmas along each pair's eigen-directions, weakest first
    z2 = errors_in_claimed_sigmas(errors, informations) ** 2
    assert len(z2) >= 6
    # the pipe's slide and roll hold almost nothing; the four observed directions, each 1 if honest
    # (chi-square over 4 x >= 6 terms; the information without the prediction's error gave ~100)
    assert 0.3 <= z2[:, 2:].mean() <= 3.0, z2.round(2)
    assert z2.sum(axis=1).mean() / 6.0 <= 2.5, z2.sum(axis=1).round(1)
