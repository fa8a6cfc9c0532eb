"""The graph estimator on a short simulated LiDAR mission, scored against its truth."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from test_slam_ring import _errors, _rms, _run  # shared scoring helpers


def test_lidar_diameter_cross_track_and_half_the_odometry_error(lidar_straight: Path) -> None:
    true_d = json.loads((lidar_straight / "truth.json").read_text())["diameter_m"]
    products = _run(lidar_straight)
    longest = max((p for p in products.pieces if np.isfinite(p.radius_sigma_m)), key=lambda p: p.end_m - p.start_m)
    assert abs(2.0 * longest.radius_m - true_d) < 1e-3
    along, cross = _errors(products.trajectory, lidar_straight)
    assert _rms(cross) < 2e-3
    along_dr, cross_dr = _errors(_run(lidar_straight, method="odometry").trajectory, lidar_straight)
    ape = np.sqrt(_rms(along) ** 2 + _rms(cross) ** 2)
    ape_dr = np.sqrt(_rms(along_dr) ** 2 + _rms(cross_dr) ** 2)
    assert ape < 0.5 * ape_dr
