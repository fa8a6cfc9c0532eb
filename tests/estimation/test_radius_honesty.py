"""Is the diameter σ honest?  Three short seeded LiDAR missions against a closed form and their own errors.

Three runs cannot measure a coverage, but they can catch a σ that is wildly
off in either direction:

* the closed form: the wall points of a piece, residual scatter ``σ_w`` about
  the estimated cylinder, fix its radius to ``σ_w/√n`` when the ``n`` points
  are independent and go all round (the LiDAR sees the whole circumference),
  plus the correlated wall term ``radius_sigma_correlated_m`` once per
  stretch; the reported marginal σ must lie within a factor 2.5 of it (a
  floor or an inflation 30× too wide fails, and so does double counting);
* the errors: each ``|z| = |d̂ − d|/σ`` must stay below 3.3 (two-sided 0.1 %
  for an honest σ) and the three together ``Σz² ≥ 0.03``, which an honest σ
  misses with probability 1.4e-3 (χ²₃), a σ ten times too wide nearly always.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pipeslam.pipeline import estimate, resolve_config
from pipeslam.products import RunProducts
from pipeslam.sim import load_scenario, write_simulation

SEEDS = (61, 62, 63)
SHORT = ["robot.travel_m=0.4", "robot.speed_mps=0.2", "robot.stops=[]"]
WALL_GATE_M = 0.02


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> list[tuple[RunProducts, float, float]]:
    """(products, true diameter, radius_sigma_correlated_m) of three short lab missions."""
    out = []
    for seed in SEEDS:
        mission = write_simulation(load_scenario("lab", SHORT), tmp_path_factory.mktemp(f"lab{seed}") / "m", seed=seed)
        config = resolve_config(mission)
        true_d = float(json.loads((Path(mission) / "truth.json").read_text())["diameter_m"])
        out.append((estimate(mission, config), true_d, config.estimator.radius_sigma_correlated_m))
    return out


def _piece(products: RunProducts):
    pieces = [p for p in products.pieces if p.kind == "straight" and np.isfinite(p.radius_sigma_m)]
    assert pieces, "no straight piece with a radius sigma"
    return max(pieces, key=lambda p: p.end_m - p.start_m)


def test_reported_sigma_within_a_factor_of_the_closed_form(runs) -> None:
    for products, _, sigma_c in runs:
        piece = _piece(products)
        o, d = piece.T_map_axis[:3, 3], piece.T_map_axis[:3, 0]
        rel = products.points_map - o
        e = np.linalg.norm(np.cross(rel, d), axis=1) - piece.radius_m
        wall = np.abs(e) < WALL_GATE_M
        closed = np.sqrt(np.mean(e[wall] ** 2) / wall.sum() + sigma_c**2)
        assert 1 / 2.5 < piece.radius_sigma_m / closed < 2.5, (piece.radius_sigma_m, closed)


def test_errors_against_the_reported_sigma(runs) -> None:
    z = []
    for products, true_d, _ in runs:
        piece = _piece(products)
        z.append((2.0 * piece.radius_m - true_d) / (2.0 * piece.radius_sigma_m))
    z = np.array(z)
    assert np.all(np.abs(z) < 3.3), z
    assert np.sum(z**2) >= 0.03, z
