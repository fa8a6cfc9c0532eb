"""The MID-70 model: rosette coverage and non-repetition, range noise, tags and outliers."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree
from sim_helpers import scenario

from pipeslam.geometry import transform_points
from pipeslam.sim.lidar import rosette_directions
from pipeslam.sim.mission import simulate_mission
from pipeslam.types import Role

FOV = 70.4
PRISMS = (159.85, -286.11)


def _plane(d: np.ndarray) -> np.ndarray:
    """Directions as (angle from boresight)·(cos az, sin az) in degrees."""
    theta = np.degrees(np.arccos(np.clip(d[:, 0], -1, 1)))
    az = np.arctan2(d[:, 2], d[:, 1])
    return np.stack([theta * np.cos(az), theta * np.sin(az)], axis=1)


def test_rosette_covers_the_whole_field_of_view_in_one_second() -> None:
    t = np.arange(100_000) / 100_000.0
    xy = _plane(rosette_directions(t, FOV, PRISMS))
    radius = np.hypot(xy[:, 0], xy[:, 1])
    assert radius.max() <= FOV / 2 + 1e-9
    assert radius.max() > FOV / 2 - 0.05
    # every 1°×1° cell whose centre lies inside the field of view holds points
    g = np.arange(-FOV / 2 + 0.5, FOV / 2, 1.0)
    cx, cy = np.meshgrid(g, g)
    cells = np.stack([cx.ravel(), cy.ravel()], axis=1)
    cells = cells[np.hypot(cells[:, 0], cells[:, 1]) < FOV / 2 - 0.75]
    dist, _ = cKDTree(xy).query(cells)
    assert dist.max() < 0.5


def test_rosette_never_repeats_within_a_second() -> None:
    frame = 10_000
    t = np.arange(10 * frame) / 100_000.0
    xy = _plane(rosette_directions(t, FOV, PRISMS)).reshape(10, frame, 2)
    tree = cKDTree(xy[0])
    for k in range(1, 10):
        dist, _ = tree.query(xy[k])
        assert np.mean(dist < 1e-3) < 0.01, f"frame {k} repeats frame 0"
        assert np.median(np.linalg.norm(xy[k] - xy[0], axis=1)) > 1.0


def _world_points(sim, scan) -> np.ndarray:
    t = (scan.t_ns + scan.point_offset_ns - sim.start_ns) * 1e-9
    T = sim.motion.pose(t) @ sim.T_base_sensor
    return np.einsum("nij,nj->ni", T[:, :3, :3], scan.points) + T[:, :3, 3]


def test_range_noise_tags_and_outliers_in_a_clean_pipe() -> None:
    sc = scenario(lidar={"points_per_second": 50000.0, "outlier_tagged": 0.02, "outlier_untagged": 0.002,
                         "range_noise_m": 0.002, "short_noise_m": 0.0, "mixed_pixel_jump": 10.0,
                         "extrinsic": {"xyz": [0.1, 0.0, 0.09], "rpy_deg": [0.0, 0.0, 0.0]}})
    sim = simulate_mission(sc, seed=3)
    scans = [m.record for m in sim.messages() if m.role is Role.LIDAR][:5]
    residual, tags, ranges, range_err = [], [], [], []
    for scan in scans:
        p = _world_points(sim, scan)
        t = (scan.t_ns + scan.point_offset_ns - sim.start_ns) * 1e-9
        origin = (sim.motion.pose(t) @ sim.T_base_sensor)[:, :3, 3]
        d = (p - origin) / np.linalg.norm(p - origin, axis=1)[:, None]
        radial = np.hypot(p[:, 1], p[:, 2])
        cos_n = (d[:, 1] * p[:, 1] + d[:, 2] * p[:, 2]) / radial  # ray · outward wall normal
        residual.append(radial - 0.15)
        range_err.append((radial - 0.15) / cos_n)
        tags.append(scan.tag)
        ranges.append(np.linalg.norm(scan.points, axis=1))
        assert scan.point_offset_ns.min() >= 0 and scan.point_offset_ns.max() < 100_000_000
    res, tag, rng_m, err = (np.concatenate(a) for a in (residual, tags, ranges, range_err))
    assert rng_m.min() >= sc.lidar.blind_m
    good = tag == 0
    assert np.mean(np.abs(res[good]) < 0.02) > 0.99
    # outliers sit on tagged points, and a few untagged ones are left
    assert np.mean(np.abs(res[~good]) > 0.02) > 0.5
    assert 0 < np.mean(np.abs(res[good]) > 0.02) < 0.01
    assert set(np.unique(tag)) <= {0, 1, 2, 3}
    # range noise along the ray: robust σ of the range error equals the configured 2 mm
    e = err[good & (np.abs(res) < 0.02)]
    sigma = 1.4826 * np.median(np.abs(e - np.median(e)))
    assert abs(sigma - 0.002) < 0.0003


def test_points_are_in_the_lidar_frame_of_their_own_time() -> None:
    sc = scenario(lidar={"points_per_second": 20000.0, "range_noise_m": 0.0, "short_noise_m": 0.0,
                         "outlier_tagged": 0.0, "outlier_untagged": 0.0, "false_tag": 0.0,
                         "mixed_pixel_jump": 10.0, "extrinsic": {"xyz": [0.1, 0.02, 0.08], "rpy_deg": [0, -3, 2]}},
                  robot={"start_m": 0.3, "travel_m": 0.5, "speed_mps": 0.3, "ramp_s": 0.3, "standstill_s": 0.0})
    sim = simulate_mission(sc, seed=4)
    scans = [m.record for m in sim.messages() if m.role is Role.LIDAR]
    moving = scans[len(scans) // 2]
    p = _world_points(sim, moving)
    np.testing.assert_allclose(np.hypot(p[:, 1], p[:, 2]), 0.15, atol=1e-6)
    # using the frame-start pose for every point instead leaves motion distortion
    T0 = sim.motion.pose(np.array([(moving.t_ns - sim.start_ns) * 1e-9]))[0] @ sim.T_base_sensor
    p0 = transform_points(T0, moving.points)
    assert np.abs(np.hypot(p0[:, 1], p0[:, 2]) - 0.15).max() > 1e-3
