"""The analysis on the simulator's own pipe: its sewer's joints, dents, deposit and oval piece.

The map is made cheaply by casting rays from the true base positions into the
simulator's pipe (no scans, no estimation), so this checks the analysis and
the conventions (chainage from the first pose, clock, depth sign) against the
simulator's truth.json, not the estimator.
"""

from __future__ import annotations

import numpy as np
import pytest

from pipeslam.analysis import analyze
from pipeslam.config import PipeslamConfig
from pipeslam.geometry import invert, transform_points
from pipeslam.products import RunProducts

sim = pytest.importorskip("pipeslam.sim.mission")
scenario = pytest.importorskip("pipeslam.sim.scenario")
raycast = pytest.importorskip("pipeslam.sim.raycast")


def _wrap(a: float) -> float:
    return (a + 180.0) % 360.0 - 180.0


@pytest.fixture(scope="module")
def sewer():
    mission = sim.simulate_mission(scenario.load_scenario("sewer"), seed=1)
    traj = mission.truth_trajectory
    rng = np.random.default_rng(0)
    pos_w = transform_points(invert(mission.T_map_W), traj.positions)
    n = 220_000
    origin = pos_w[rng.integers(0, len(pos_w), n)] + np.array([0.0, 0.0, 0.05])
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    hits = raycast.cast_rays(mission.pipe, origin, d, 2.0)
    ok = np.isfinite(hits.range_m)
    pts = transform_points(mission.T_map_W, hits.points[ok]) + rng.normal(
        0.0, 0.003, (int(ok.sum()), 3)
    )
    products = RunProducts(
        method="truth", mode="batch", sensor="lidar", trajectory=traj, points_map=pts
    )
    return mission.truth, analyze(products, PipeslamConfig())


def test_every_sim_defect_and_joint_is_found(sewer):
    truth, analysis = sewer
    for t in truth["anomalies"]:
        if t["kind"] == "end":
            continue  # a closed end needs the points' poses (not in this cheap map)
        near = [
            a
            for a in analysis.anomalies
            if a.kind == t["kind"] and abs(a.chainage_m - t["chainage_m"]) <= 0.05
        ]
        assert len(near) == 1, (t, [(a.kind, round(a.chainage_m, 3)) for a in analysis.anomalies])
        a = near[0]
        if t["kind"] in ("dent", "deposit", "obstacle"):
            assert abs(_wrap(a.clock_deg - t["clock_deg"])) <= 20.0
            assert a.depth_m == pytest.approx(t["depth_m"], abs=0.002)
        if t["kind"] == "joint_gap":
            assert a.depth_m == pytest.approx(t["depth_m"], abs=0.003)  # outward: negative
    kinds = {t["kind"] for t in truth["anomalies"]}
    assert all(a.kind in kinds for a in analysis.anomalies)


def test_sim_oval_piece_and_mission_diameter(sewer):
    truth, analysis = sewer
    assert analysis.diameter_m == pytest.approx(truth["diameter_m"], abs=5e-4)
    for piece in truth["pieces"]:
        inner = (analysis.profile.chainage_m > piece["start_m"] + 0.2) & (
            analysis.profile.chainage_m < piece["end_m"] - 0.2
        )
        ovality = np.nanmedian(analysis.profile.ovality[inner])
        assert ovality == pytest.approx(piece["ovality"], abs=0.003), piece


@pytest.fixture(scope="module")
def pirate():
    """The PIRATE rig's 118 mm pipe: obstacle, 90° elbow of 0.177 m radius, T-junction (base on the axis)."""
    mission = sim.simulate_mission(scenario.load_scenario("pirate"), seed=1)
    traj = mission.truth_trajectory
    rng = np.random.default_rng(1)
    pos_w = transform_points(invert(mission.T_map_W), traj.positions)
    n = 150_000
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    hits = raycast.cast_rays(mission.pipe, pos_w[rng.integers(0, len(pos_w), n)], d, 1.0)
    ok = np.isfinite(hits.range_m)
    pts = transform_points(mission.T_map_W, hits.points[ok]) + rng.normal(
        0.0, 0.002, (int(ok.sum()), 3)
    )
    products = RunProducts(
        method="truth", mode="batch", sensor="ring", trajectory=traj, points_map=pts
    )
    return mission.truth, analyze(products, PipeslamConfig())


def test_sim_elbow_junction_and_obstacle(pirate):
    truth, analysis = pirate
    by_kind = {t["kind"]: t for t in truth["anomalies"]}
    bends = [a for a in analysis.anomalies if a.kind == "bend"]
    assert len(bends) == 1
    assert bends[0].chainage_m == pytest.approx(by_kind["bend"]["chainage_m"], abs=0.05)
    assert bends[0].details["bend_angle_deg"] == pytest.approx(
        by_kind["bend"]["angle_deg"], abs=3.0
    )
    assert abs(_wrap(bends[0].clock_deg - by_kind["bend"]["clock_deg"])) <= 10.0
    assert bends[0].details["bend_radius_m"] == pytest.approx(by_kind["bend"]["radius_m"], rel=0.25)
    junctions = [a for a in analysis.anomalies if a.kind == "junction"]
    assert len(junctions) == 1
    assert junctions[0].chainage_m == pytest.approx(by_kind["junction"]["chainage_m"], abs=0.05)
    assert abs(_wrap(junctions[0].clock_deg - by_kind["junction"]["clock_deg"])) <= 20.0
    # the 4 cm long box is found where it is, as high as it is, and as an obstacle (steep flanks)
    obstacle = by_kind["obstacle"]
    inward = [a for a in analysis.anomalies if a.kind in ("obstacle", "dent")]
    assert len(inward) == 1 and inward[0].kind == "obstacle"
    assert inward[0].chainage_m == pytest.approx(obstacle["chainage_m"], abs=0.05)
    assert abs(_wrap(inward[0].clock_deg - obstacle["clock_deg"])) <= 20.0
    assert inward[0].depth_m == pytest.approx(obstacle["depth_m"], abs=0.002)
    assert {a.kind for a in analysis.anomalies} <= {"bend", "junction", "obstacle"}


def test_sim_joint_deflections_and_offsets(sewer):
    """Axis geometry across joints: typical errors are small (the two joints of the oval piece
    lose their 1° deflection - a known gap), so the test pins the medians over all joints."""
    truth, analysis = sewer
    found = {round(a.chainage_m, 1): a for a in analysis.anomalies if a.kind == "joint_gap"}
    pairs = [
        (t, found[round(t["chainage_m"], 1)])
        for t in truth["anomalies"]
        if t["kind"] == "joint_gap"
    ]
    assert len(pairs) >= 8
    deflection_error = [abs(a.details["deflection_deg"] - t["deflection_deg"]) for t, a in pairs]
    offset_error = [abs(a.details["offset_m"] - t["offset_m"]) for t, a in pairs]
    assert np.median(deflection_error) < 0.2
    assert np.median(offset_error) < 0.0015
