"""Matching two axial signatures: the known shift, its sub-bin refinement, no link on a plain pipe."""

from __future__ import annotations

import sys
from pathlib import Path

import gtsam
import numpy as np
import pytest
from pipeslam.factors.keys import X

from pipeslam.config import EstimatorConfig
from pipeslam.errors import ConfigError, InputError
from pipeslam.estimation.axial_links import AxialLinker, make_axial_linker, match_profiles
from pipeslam.frontend.axial_profile import AxialProfile, axial_profile

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "frontend"))
from test_axial_profile import RADIUS, wall_points

H = 0.0025
MATCH = {"search_m": 0.25, "min_score": 40.0, "max_ratio": 0.5, "exclusion_m": 0.01, "sigma_scale": 4.0,
         "sigma_floor_m": 3e-4}


def _sparse(bins: list[int], scores: list[float]) -> AxialProfile:
    return AxialProfile(H, np.array(bins, dtype=np.int64), np.array(scores, float), np.array([1.0, 0, 0]), (0.0, 3.0))


def test_sub_bin_shift_is_the_parabola_vertex_of_the_correlation() -> None:
    # G(10) = 2·3 = 6, G(11) = 1·3 = 3, G(9) = 0: vertex at 10 + (3 − 0) / (2·9) = 10 + 1/6 bins
    earlier, later = _sparse([100, 101], [2.0, 1.0]), _sparse([90], [3.0])
    got = match_profiles(earlier, later, 10.3 * H, **{**MATCH, "min_score": 5.0})
    assert got is not None
    assert got.shift_m == pytest.approx((10 + 1 / 6) * H, rel=1e-12)
    assert got.score == pytest.approx(6.0)
    assert got.ratio == 0.0
    assert got.sigma_m == pytest.approx(max(4.0 * H / 3.0, 3e-4))  # κ h² = 9: σ = 4 h / 3


def test_the_known_shift_of_two_views_of_the_same_joints() -> None:
    rng = np.random.default_rng(11)
    joints = (1.05, 1.63, 2.41)  # pipe stations of three gaps
    for true_shift in (0.6123, 0.9871):
        a = wall_points(rng, 40_000, (0.3, 3.0), gaps_m=joints)
        b = wall_points(rng, 40_000, (0.3, 3.0), gaps_m=tuple(j - true_shift for j in joints))
        pa = axial_profile(a, np.zeros(3), np.array([1.0, 0, 0]), RADIUS)
        pb = axial_profile(b, np.zeros(3), np.array([1.0, 0, 0]), RADIUS)
        assert pa is not None and pb is not None
        got = match_profiles(pa, pb, true_shift + 0.13, **MATCH)  # the prediction 13 cm off (a slip)
        assert got is not None
        assert got.shift_m == pytest.approx(true_shift, abs=1e-3)
        assert abs(got.shift_m - true_shift) < 3.0 * got.sigma_m


def test_a_featureless_pipe_gives_no_link() -> None:
    rng = np.random.default_rng(12)
    for _ in range(5):
        pa = axial_profile(wall_points(rng, 40_000, (0.3, 3.0)), np.zeros(3), np.array([1.0, 0, 0]), RADIUS)
        pb = axial_profile(wall_points(rng, 40_000, (0.3, 3.0)), np.zeros(3), np.array([1.0, 0, 0]), RADIUS)
        assert pa is not None and pb is not None
        assert match_profiles(pa, pb, 0.8, **MATCH) is None


def test_the_linker_makes_factors_only_past_the_shortest_baseline() -> None:
    rng = np.random.default_rng(13)
    joints = (1.3, 2.2)
    linker = AxialLinker(min_baseline_m=0.5, max_baseline_m=1.35, max_links=2, min_overlap_m=0.3, match=MATCH,
                         kernel_width=3.0)
    current = gtsam.Values()
    made = []
    for k, x in enumerate((0.0, 0.3, 0.6, 0.9)):
        T = np.eye(4)
        T[0, 3] = x
        prof = axial_profile(wall_points(rng, 40_000, (0.3, 3.0), gaps_m=tuple(j - x for j in joints)), np.zeros(3),
                             np.array([1.0, 0, 0]), RADIUS)
        made.append(linker.links(k, prof, x, T, current))
        current.insert(X(k), gtsam.Pose3(T))
    assert [len(f) for f in made] == [0, 0, 1, 2]  # 0.6 m back from k=2; 0.6 and 0.9 m back from k=3
    assert {(j, k) for j, k, _ in linker.matched} == {(0, 2), (0, 3), (1, 3)}
    for j, k, shift in linker.matched:
        assert shift.shift_m == pytest.approx((0.0, 0.3, 0.6, 0.9)[k] - (0.0, 0.3, 0.6, 0.9)[j], abs=1e-3)
    # the factors are zero at the true poses; the two links of keyframe 3 share its noise: σ·√2
    sigmas = {(j, k): s.sigma_m for j, k, s in linker.matched}
    moved = gtsam.Values(current)
    moved.update(X(3), gtsam.Pose3(gtsam.Rot3(), np.array([0.902, 0.0, 0.0])))
    for f in made[3]:
        j = gtsam.Symbol(f.keys()[0]).index()
        e = f.unwhitenedError(moved)[0]
        assert abs(f.unwhitenedError(current)[0]) < 1e-3
        u = e / (np.sqrt(2.0) * sigmas[(j, 3)])
        # GTSAM's robust whitening: u·√w with the Cauchy weight w = 1 / (1 + (u / 3)²)
        assert f.whitenedError(moved)[0] == pytest.approx(u / np.sqrt(1.0 + (u / 3.0) ** 2), rel=1e-9)


def test_config_keeps_sensor_fixed_features_out_of_the_search() -> None:
    assert make_axial_linker(EstimatorConfig(axial_links=False)) is None
    assert make_axial_linker(EstimatorConfig()) is not None  # on by default
    with pytest.raises(ConfigError, match=r"axial_min_baseline_m .* must exceed axial_search_m"):
        make_axial_linker(EstimatorConfig(axial_links=True, axial_min_baseline_m=0.2, axial_search_m=0.25))


def test_profiles_of_different_bins_are_refused() -> None:
    other = AxialProfile(0.005, np.array([3], dtype=np.int64), np.array([1.0]), np.array([1.0, 0, 0]), (0.0, 1.0))
    with pytest.raises(InputError, match=r"binned at 0\.0025 and 0\.005 m"):
        match_profiles(_sparse([1], [1.0]), other, 0.6, **MATCH)
