"""The graph estimator on simulated laser-ring missions, scored against their truth."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pipeslam.io.tum import read_tum
from pipeslam.pipeline import estimate, resolve_config
from pipeslam.products import RunProducts
from pipeslam.types import Trajectory


def _run(mission: Path, mode: str = "batch", overrides: tuple[str, ...] = (), method: str = "pipeslam") -> RunProducts:
    return estimate(mission, resolve_config(mission, overrides=overrides), method=method, mode=mode)  # type: ignore[arg-type]


def _errors(traj: Trajectory, mission: Path) -> tuple[np.ndarray, np.ndarray]:
    """Along-track (N,) and cross-track (N, 3) position errors (m) against truth.tum."""
    truth = read_tum(mission / "truth.tum")
    t = traj.t_ns
    p_true = np.column_stack([np.interp(t, truth.t_ns, truth.T_map_base[:, i, 3]) for i in range(3)])
    x_true = truth.T_map_base[np.clip(np.searchsorted(truth.t_ns, t), 0, len(truth) - 1), :3, 0]
    e = traj.T_map_base[:, :3, 3] - p_true
    along = np.sum(e * x_true, axis=1)
    return along, e - along[:, None] * x_true


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(np.atleast_2d(x.T).T ** 2, axis=-1))))


@pytest.fixture(scope="module")
def straight_batch(ring_straight: Path) -> RunProducts:
    return _run(ring_straight)


def test_straight_diameter_within_half_mm_and_two_sigma(straight_batch: RunProducts, ring_straight: Path) -> None:
    true_d = json.loads((ring_straight / "truth.json").read_text())["diameter_m"]
    pieces = [p for p in straight_batch.pieces if np.isfinite(p.radius_sigma_m)]
    assert pieces, "no fitted pipe piece"
    longest = max(pieces, key=lambda p: p.end_m - p.start_m)
    error = 2.0 * longest.radius_m - true_d
    assert abs(error) < 0.5e-3
    assert abs(error) < 2.0 * 2.0 * longest.radius_sigma_m + 1e-5  # ±2σ of the diameter (+10 µm slack)


def test_straight_cross_track_within_2mm_and_along_no_worse_than_odometry(
    straight_batch: RunProducts, ring_straight: Path
) -> None:
    along, cross = _errors(straight_batch.trajectory, ring_straight)
    assert _rms(cross) < 2e-3
    odometry = _run(ring_straight, method="odometry")
    along_dr, _ = _errors(odometry.trajectory, ring_straight)
    # nothing in a straight pipe observes the encoder's scale: the graph must not drag it away
    assert _rms(along) < 1.1 * _rms(along_dr) + 2e-4


def test_straight_covariance_not_overconfident(straight_batch: RunProducts, ring_straight: Path) -> None:
    from pipeslam.evaluation.consistency import nees

    result = nees(straight_batch.trajectory, read_tum(ring_straight / "truth.tum"))
    assert result["unaligned"]["mean_nees"] < 2.0 * 6.0


def test_wrong_nominal_diameter_changes_nothing(straight_batch: RunProducts, ring_straight: Path) -> None:
    wrong = _run(ring_straight, overrides=("pipe.nominal_diameter_m=0.3",))
    np.testing.assert_allclose(wrong.trajectory.T_map_base, straight_batch.trajectory.T_map_base, atol=1e-9)
    np.testing.assert_allclose([p.radius_m for p in wrong.pieces], [p.radius_m for p in straight_batch.pieces])


def test_online_ends_within_5mm_of_batch(straight_batch: RunProducts, ring_straight: Path) -> None:
    online = _run(ring_straight, mode="online")
    np.testing.assert_array_equal(online.trajectory.t_ns, straight_batch.trajectory.t_ns)
    gap = np.linalg.norm(online.trajectory.T_map_base[:, :3, 3] - straight_batch.trajectory.T_map_base[:, :3, 3], axis=1)
    assert gap.max() < 5e-3


def test_elbow_angle_within_3_deg(ring_elbow: Path) -> None:
    truth = json.loads((ring_elbow / "truth.json").read_text())
    true_angles = [p["bend_angle_deg"] for p in truth["pieces"] if p["kind"] == "bend"]
    products = _run(ring_elbow)
    angles = [p.bend_angle_deg for p in products.pieces if p.bend_angle_deg is not None]
    assert len(angles) == len(true_angles) == 1
    assert abs(angles[0] - true_angles[0]) < 3.0


def test_base_off_the_axis_keeps_diameter_and_cross_track(ring_off_axis: Path) -> None:
    true_d = json.loads((ring_off_axis / "truth.json").read_text())["diameter_m"]
    products = _run(ring_off_axis)
    longest = max((p for p in products.pieces if np.isfinite(p.radius_sigma_m)), key=lambda p: p.end_m - p.start_m)
    assert abs(2.0 * longest.radius_m - true_d) < 0.5e-3
    _, cross = _errors(products.trajectory, ring_off_axis)
    assert _rms(cross) < 2e-3


def test_online_window_shorter_than_a_bend_keeps_the_last_radius(ring_elbow: Path) -> None:
    # through the elbow no fit touches the piece for longer than a 0.3 m window, so its
    # radius leaves the window while it is still the current piece; asking the smoother
    # for it raised "r0 does not exist"
    batch = _run(ring_elbow)
    online = _run(ring_elbow, mode="online", overrides=("estimator.online_lag_m=0.3",))
    assert len(online.trajectory) == len(batch.trajectory)
    true_radius = json.loads((ring_elbow / "truth.json").read_text())["diameter_m"] / 2.0
    assert online.pieces and all(abs(p.radius_m - true_radius) < 0.5e-3 for p in online.pieces)
