"""The ring front end over a simulated mission (pipeslam.sim), scored against its ground truth."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from pipeslam.config import load_config
from pipeslam.frontend.ring import RingFrontend, RingMeasurement
from pipeslam.geometry import transform_points
from pipeslam.types import Role

sim = pytest.importorskip("pipeslam.sim")

SHORT = ["robot.travel_m=1.0", "robot.speed_mps=0.2", "robot.stops=[]", "robot.standstill_s=0.5"]


@pytest.fixture(scope="module")
def run() -> tuple[object, object, list[RingMeasurement]]:
    mission = sim.simulate_mission(sim.load_scenario("pirate", SHORT), seed=3)
    config = load_config(base=mission.mission_config)
    frontend = RingFrontend(config)
    out = [frontend.process(m.record) for m in mission.messages() if m.role is Role.RING]
    assert frontend.counts["frames"] == len(out) > 50
    return mission, config, [m for m in out if m is not None and m.fit is not None]


def _chainage_and_axis(truth: dict, points_map: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Chainage (N,) of points (N, 3) on the truth centerline, and their distance from it (N,)."""
    xyz = np.asarray(truth["centerline"]["xyz"], dtype=float)
    chain = np.asarray(truth["centerline"]["chainage_m"], dtype=float)
    j = cKDTree(xyz).query(points_map)[1]
    a, b = np.clip(j - 1, 0, len(xyz) - 1), np.clip(j + 1, 0, len(xyz) - 1)
    t = xyz[b] - xyz[a]
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    d = points_map - xyz[j]
    along = np.einsum("ij,ij->i", d, t)
    return chain[j] + along, np.linalg.norm(d - along[:, None] * t, axis=1)


def _straight(truth: dict, chainage: np.ndarray, margin_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Mask of chainages inside straight pieces (margin from their ends) and the piece diameter."""
    inside = np.zeros(chainage.shape, dtype=bool)
    diameter = np.full(chainage.shape, np.nan)
    for piece in truth["pieces"]:
        if piece["kind"] == "straight":
            sel = (chainage > piece["start_m"] + margin_m) & (chainage < piece["end_m"] - margin_m)
            inside |= sel
            diameter[sel] = piece["diameter_m"]
    return inside, diameter


def _T_map_ring(mission, config, measurements: list[RingMeasurement]) -> np.ndarray:
    traj = mission.truth_trajectory
    idx = np.searchsorted(traj.t_ns, [m.t_ns for m in measurements])
    assert np.array_equal(traj.t_ns[idx], [m.t_ns for m in measurements])
    return traj.T_map_base[idx] @ config.ring.extrinsic.T_base_sensor


def test_median_diameter_on_straight_pipe(run) -> None:
    mission, config, ms = run
    T = _T_map_ring(mission, config, ms)
    # where each ring meets the wall: ring_x_m ahead of the sensor along its axis
    look = T[:, :3, 3] + T[:, :3, 0] * np.array([m.fit.ring_x_m for m in ms])[:, None]
    chainage, _ = _chainage_and_axis(mission.truth, look)
    straight, diameter = _straight(mission.truth, chainage, margin_m=0.1)
    assert straight.sum() > 40
    errors = np.array([m.fit.diameter_m for m in ms])[straight] - diameter[straight]
    assert np.median(np.abs(errors)) <= 0.3e-3


def test_no_reflection_left_among_the_wall_points(run) -> None:
    mission, config, ms = run
    T = _T_map_ring(mission, config, ms)
    wall_map = np.concatenate(
        [transform_points(Tk, m.points_ring[m.wall_mask]) for Tk, m in zip(T, ms, strict=True)]
    )
    chainage, rho = _chainage_and_axis(mission.truth, wall_map)
    straight, diameter = _straight(mission.truth, chainage, margin_m=0.1)
    near_anomaly = np.zeros(chainage.shape, dtype=bool)
    for a in mission.truth["anomalies"]:
        half = 0.5 * a["length_m"] + 0.02
        near_anomaly |= np.abs(chainage - a["chainage_m"]) < half
    sel = straight & ~near_anomaly
    assert sel.sum() > 10_000
    deviation = rho[sel] - 0.5 * diameter[sel]
    assert np.max(np.abs(deviation)) < 2e-3  # reflections sit a centimetre or more outside
