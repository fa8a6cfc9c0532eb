"""Dent depths from the wall points: a dome's crest, not a cell average nor the noisiest point."""

from __future__ import annotations

import numpy as np
import pytest

from pipeslam.analysis import analyze
from pipeslam.analysis.peaks import dome_peak
from pipeslam.analysis.synthetic import SyntheticDefect, make_pipe_cloud
from pipeslam.config import PipeslamConfig


def _raised_cosine(u: np.ndarray) -> np.ndarray:
    return np.where(np.abs(u) < 1, 0.5 * (1 + np.cos(np.pi * u)), 0.0)


def _dome(rng, n, depth, noise, shape="cosine"):
    """Points (x, y in cells of 2 cm × 5°) over a dent 15 cm × 40° long and wide, crest at
    (0.3, −0.4) cells, in a smoothed grid's half-maximum region."""
    x, y = rng.uniform(-3.0, 3.0, n), rng.uniform(-3.0, 3.0, n)
    u, v = (x - 0.3) / 3.75, (y + 0.4) / 4.0
    if shape == "cosine":
        z = depth * _raised_cosine(u) * _raised_cosine(v)
    else:
        z = depth * np.exp(-0.5 * (u**2 + v**2) / 0.42**2)
    z = z + rng.normal(0.0, noise, n)
    half = ((x - 0.3) / 4.5) ** 2 + ((y + 0.4) / 5.0) ** 2 <= 0.3  # a smoothed half-maximum region
    return x[half], y[half], z[half]


@pytest.mark.parametrize(("shape", "bias"), [("cosine", 0.0003), ("gauss", 0.0006)])
def test_crest_of_noisy_dome_within_half_a_millimetre(shape, bias):
    """The quadric leaves out the dome's quartic term: over the top 40 % it reads a raised
    cosine ~1 % and a Gaussian ~3 % shallow; the noise (2 mm per point) adds 0.2 mm."""
    rng = np.random.default_rng(5)
    errors = []
    for _ in range(20):
        x, y, z = _dome(rng, 2000, 0.015, 0.002, shape=shape)
        peak, xs, ys = dome_peak(x, y, z)
        errors.append(peak - 0.015)
        assert abs(xs - 0.3) < 0.5 and abs(ys + 0.4) < 0.5
    errors = np.array(errors)
    assert abs(errors.mean()) < bias
    assert np.abs(errors).max() < 0.001


def test_crest_robust_to_one_view_misplaced():
    """A fifth of the points read 4 cm beside where they are mapped (one view misregistered):
    near the crest they only ever read shallower.  The least-absolute-deviation fit keeps
    the crest within 0.6 mm (a least-squares quadric: 0.8 mm shallow)."""
    rng = np.random.default_rng(9)
    errors = []
    for _ in range(20):
        n = 2000
        x, y = rng.uniform(-3.0, 3.0, n), rng.uniform(-3.0, 3.0, n)
        moved = rng.random(n) < 0.2
        angle = rng.uniform(0.0, 2 * np.pi)
        xr, yr = x + 2.0 * moved * np.cos(angle), y + 2.0 * moved * np.sin(angle)
        z = 0.015 * _raised_cosine((xr - 0.3) / 3.75) * _raised_cosine((yr + 0.4) / 4.0)
        z = z + rng.normal(0.0, 0.0015, n)
        half = ((x - 0.3) / 4.5) ** 2 + ((y + 0.4) / 5.0) ** 2 <= 0.3
        errors.append(dome_peak(x[half], y[half], z[half])[0] - 0.015)
    assert abs(np.mean(errors)) < 0.0006


def test_no_crest_is_nan():
    rng = np.random.default_rng(1)
    x, y = rng.uniform(-3, 3, 300), rng.uniform(-3, 3, 300)
    bowl = 0.001 * (x**2 + y**2) + rng.normal(0, 1e-4, 300)  # outward: no maximum
    assert np.isnan(dome_peak(x, y, bowl)[0])
    assert np.isnan(dome_peak(x[:8], y[:8], -bowl[:8])[0])  # too few points


def test_dent_depths_on_a_noisy_wall_at_cell_corners():
    """Dents whose crest lies on a grid cell's corner (the grid's worst case), 2 mm point
    noise at 6 points/cm²: each depth within 1 mm (the old cell-median quadric read the
    15 mm dent 1.2–1.9 mm shallow here)."""
    defects = [
        SyntheticDefect("dent", 1.0, 60.0, 0.015, 0.15, 40.0),
        SyntheticDefect("dent", 2.2, 295.0, 0.012, 0.15, 35.0),
    ]
    errors = []
    for seed in (2, 3):
        pipe = make_pipe_cloud(
            length_m=3.2, defects=defects, noise_m=0.002, density_per_cm2=6.0, seed=seed
        )
        found = analyze(pipe.to_products(), PipeslamConfig()).anomalies
        for d in defects:
            match = [a for a in found if a.kind == "dent" and abs(a.chainage_m - d.chainage_m) < 0.05]
            assert len(match) == 1, [(a.kind, round(a.chainage_m, 3)) for a in found]
            errors.append(match[0].depth_m - d.depth_m)
    assert np.abs(errors).max() < 0.001, errors
