"""The radius σ of a keyframe's fit, combined over a piece as the graph does, against closed forms and a Monte-Carlo.

A full circle of ``n`` points with independent radial noise ``σ_p`` fixes its
radius to ``σ_p/√n`` (the offset and tilt parameters are orthogonal to it);
``K`` keyframes' priors on one radius add their information, so an honest
combination is ``σ_p/√(K n)``, and a radius error common to all of them
(``σ_c``, shared by every keyframe that sees the same wall) adds ``σ_c²`` once.
"""

from __future__ import annotations

import numpy as np
import pytest
from pipeslam.factors.axis_line import radius_measurement_sigma

from pipeslam.cylinder import fit_cylinder

RADIUS_M = 0.2
SIGMA_P = 1e-3
N_POINTS = 1500
SPACING_M = 0.1


def _wall(rng: np.random.Generator, x0: float, length: float, offset_m: float) -> np.ndarray:
    """Points (N_POINTS, 3) of the cylinder of radius RADIUS_M + offset_m about x, x in [x0, x0 + length]."""
    x = x0 + length * rng.random(N_POINTS)
    theta = 2.0 * np.pi * rng.random(N_POINTS)
    r = RADIUS_M + offset_m + SIGMA_P * rng.standard_normal(N_POINTS)
    return np.column_stack([x, r * np.cos(theta), r * np.sin(theta)])


def _piece(rng: np.random.Generator, k: int, length: float, correlated_m: float, offset_m: float):
    """The information-weighted radius of k keyframes' fits and its σ, as the piece's radius marginal."""
    radii, sigmas = [], []
    for i in range(k):
        points = _wall(rng, i * SPACING_M, length, offset_m)
        fit = fit_cylinder(points, sigmas=np.full(N_POINTS, SIGMA_P), init=(np.zeros(3), np.array([1.0, 0, 0]), RADIUS_M))
        radii.append(fit.radius_m)
        sigmas.append(radius_measurement_sigma(fit, points, SPACING_M, 1.0, correlated_m))
    w = 1.0 / np.array(sigmas) ** 2
    return float(w @ np.array(radii) / w.sum()), float(1.0 / np.sqrt(w.sum()))


def test_one_fit_of_a_full_circle_has_the_closed_form_sigma() -> None:
    rng = np.random.default_rng(3)
    points = _wall(rng, 0.0, 0.5, 0.0)
    fit = fit_cylinder(points, sigmas=np.full(N_POINTS, SIGMA_P))
    expected = SIGMA_P / np.sqrt(N_POINTS)
    assert radius_measurement_sigma(fit, points, SPACING_M) == pytest.approx(expected, rel=0.1)
    # the wall spans 0.5 m seen every 0.1 m: 5 keyframes share each stretch, each carries 5 σ_c²
    with_c = radius_measurement_sigma(fit, points, SPACING_M, 1.0, 2e-5)
    assert with_c**2 == pytest.approx(fit.radius_sigma_m**2 + 5.0 * 2e-5**2, rel=0.01)


def test_independent_fits_combine_to_the_closed_form_and_the_monte_carlo_spread() -> None:
    """σ_c = 0: K fits with independent noise; the combined σ is σ_p/√(K n) and the spread of 40 trials matches it."""
    rng = np.random.default_rng(4)
    k, trials = 5, 40
    results = np.array([_piece(rng, k, 0.3, 0.0, 0.0) for _ in range(trials)])
    expected = SIGMA_P / np.sqrt(k * N_POINTS)
    assert np.median(results[:, 1]) == pytest.approx(expected, rel=0.1)
    spread = float(np.sqrt(np.mean((results[:, 0] - RADIUS_M) ** 2)))
    # the rms of 40 normal draws lies within ±35 % of its σ with probability > 0.999
    assert 0.65 < spread / expected < 1.35


def test_a_shared_wall_error_is_counted_once_not_averaged_away() -> None:
    """All K keyframes see the same 0.5 m of wall (n_c = K) whose radius is off by δ ~ N(0, σ_c) per trial."""
    rng = np.random.default_rng(5)
    k, trials, sigma_c = 5, 40, 6e-5
    length = k * SPACING_M  # every keyframe's fit spans the whole stretch: n_c = K
    offsets = sigma_c * rng.standard_normal(trials)
    results = np.array([_piece(rng, k, length, sigma_c, d) for d in offsets])
    expected = np.sqrt(SIGMA_P**2 / (k * N_POINTS) + sigma_c**2)
    assert np.median(results[:, 1]) == pytest.approx(expected, rel=0.1)
    spread = float(np.sqrt(np.mean((results[:, 0] - RADIUS_M) ** 2)))
    assert 0.65 < spread / expected < 1.35
    # treating the shared error as independent (σ_c/√K) would claim a σ this much too small
    naive = np.sqrt(SIGMA_P**2 / (k * N_POINTS) + sigma_c**2 / k)
    assert spread / naive > 1.3  # expected/naive is 2.1 here; the spread is within ±35 % of expected
