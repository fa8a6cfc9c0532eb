"""Profile: diameter, ovality and capacity loss against the truth of synthetic pipes."""

from __future__ import annotations

import numpy as np
import pytest

from pipeslam.analysis import analyze
from pipeslam.analysis.synthetic import SyntheticDefect, make_pipe_cloud
from pipeslam.config import PipeslamConfig


@pytest.mark.parametrize(
    ("ovality", "axis_deg", "radius"), [(0.03, 0.0, 0.15), (0.06, 35.0, 0.25), (0.01, 120.0, 0.10)]
)
def test_ovality_within_0_3_percentage_points(ovality, axis_deg, radius):
    pipe = make_pipe_cloud(
        length_m=4.0,
        radius_m=radius,
        ovality=ovality,
        ovality_axis_deg=axis_deg,
        density_per_cm2=1.5,
        seed=7,
    )
    analysis = analyze(pipe.to_products(), PipeslamConfig())
    p = analysis.profile
    ok = np.isfinite(p.ovality)
    assert ok.sum() >= 30
    assert np.median(p.ovality[ok]) == pytest.approx(ovality, abs=0.003)
    assert np.all(np.abs(p.ovality[ok] - ovality) < 0.01)
    # the ellipse's axes: D_max = 2a, D_min = 2b with a, b = R(1 ± o/2)
    assert np.median(p.max_diameter_m[ok]) == pytest.approx(
        2 * radius * (1 + ovality / 2), abs=1e-3
    )
    assert np.median(p.min_diameter_m[ok]) == pytest.approx(
        2 * radius * (1 - ovality / 2), abs=1e-3
    )
    assert analysis.anomalies == []


def test_diameter_and_its_sigma_on_a_round_pipe():
    noise = 0.003
    pipe = make_pipe_cloud(length_m=4.0, radius_m=0.2, density_per_cm2=1.5, noise_m=noise, seed=8)
    analysis = analyze(pipe.to_products(), PipeslamConfig())
    p = analysis.profile
    ok = np.isfinite(p.diameter_m)
    z = (p.diameter_m[ok] - 0.4) / p.diameter_sigma_m[ok]
    # slice sigmas are honest: the normalised errors have spread ~1
    assert 0.6 < np.std(z) < 1.6
    assert np.median(np.abs(p.diameter_m[ok] - 0.4)) < 3 * np.median(p.diameter_sigma_m[ok])
    assert analysis.diameter_m == pytest.approx(0.4, abs=5e-4)
    assert analysis.rmse_m == pytest.approx(noise, rel=0.3)
    assert np.nanmax(p.capacity_loss) == 0.0


def test_capacity_loss_of_a_deposit_matches_the_segment_area():
    radius, depth = 0.15, 0.03
    pipe = make_pipe_cloud(
        length_m=5.0,
        radius_m=radius,
        density_per_cm2=2.0,
        seed=9,
        defects=[SyntheticDefect("deposit", 2.5, 180.0, depth, 1.5, 0.0)],
    )
    analysis = analyze(pipe.to_products(), PipeslamConfig())
    # a flat bed of height h in a circle of radius R cuts the circular segment
    # A = R² acos((R−h)/R) − (R−h) sqrt(2Rh − h²)
    h = depth
    area = radius**2 * np.arccos((radius - h) / radius) - (radius - h) * np.sqrt(
        2 * radius * h - h**2
    )
    p = analysis.profile
    inside = np.abs(p.chainage_m - 2.5) < 0.5
    assert np.median(p.capacity_loss[inside]) == pytest.approx(area / (np.pi * radius**2), rel=0.15)
    assert np.nanmax(p.capacity_loss[np.abs(p.chainage_m - 2.5) > 1.0]) < 0.002
