"""The graph estimator on a short simulated LiDAR mission, scored against its truth."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from test_slam_ring import _errors, _rms, _run  # shared scoring helpers

from pipeslam.products import RunProducts


@pytest.fixture(scope="module")
def lidar_batch(lidar_straight: Path) -> RunProducts:
    return _run(lidar_straight)


def test_lidar_diameter_cross_track_and_half_the_odometry_error(
    lidar_batch: RunProducts, lidar_straight: Path
) -> None:
    true_d = json.loads((lidar_straight / "truth.json").read_text())["diameter_m"]
    products = lidar_batch
    longest = max(
        (p for p in products.pieces if np.isfinite(p.radius_sigma_m)),
        key=lambda p: p.end_m - p.start_m,
    )
    assert abs(2.0 * longest.radius_m - true_d) < 1e-3
    along, cross = _errors(products.trajectory, lidar_straight)
    assert _rms(cross) < 2e-3
    along_dr, cross_dr = _errors(_run(lidar_straight, method="odometry").trajectory, lidar_straight)
    ape = np.sqrt(_rms(along) ** 2 + _rms(cross) ** 2)
    ape_dr = np.sqrt(_rms(along_dr) ** 2 + _rms(cross_dr) ** 2)
    assert ape < 0.5 * ape_dr


def test_lidar_wrong_nominal_diameter_does_not_pull_the_estimate(
    lidar_batch: RunProducts, lidar_straight: Path
) -> None:
    """A nominal diameter 4 cm off the true 45 cm: the piece diameters move by under 0.05 mm."""
    true_d = json.loads((lidar_straight / "truth.json").read_text())["diameter_m"]
    for wrong in (true_d - 0.04, true_d + 0.04):
        products = _run(lidar_straight, overrides=(f"pipe.nominal_diameter_m={wrong}",))
        assert len(products.pieces) == len(lidar_batch.pieces)
        for p, q in zip(products.pieces, lidar_batch.pieces, strict=True):
            assert abs(p.radius_m - q.radius_m) < 0.025e-3


def test_lidar_online_ends_within_5_mm_of_batch(
    lidar_batch: RunProducts, lidar_straight: Path
) -> None:
    online = _run(lidar_straight, mode="online")
    common, i_on, i_b = np.intersect1d(
        online.trajectory.t_ns, lidar_batch.trajectory.t_ns, return_indices=True
    )
    assert len(common) == len(lidar_batch.trajectory)
    gap = online.trajectory.T_map_base[i_on, :3, 3] - lidar_batch.trajectory.T_map_base[i_b, :3, 3]
    assert float(np.linalg.norm(gap, axis=1).max()) < 5e-3
