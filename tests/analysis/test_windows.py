"""Windowed analysis of a long map against the whole-map analysis of the same synthetic pipe."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pipeslam.analysis import analyze
from pipeslam.analysis.synthetic import SyntheticDefect, make_pipe_cloud
from pipeslam.analysis.windows import analyze_mission
from pipeslam.config import PipeslamConfig
from pipeslam.errors import ConfigError, EstimationError

_DEFECTS = [
    SyntheticDefect("dent", 1.6, 90.0, 0.010, 0.15, 40.0),
    SyntheticDefect("obstacle", 2.95, 180.0, 0.012, 0.10, 30.0),  # near a core boundary (3 m)
    SyntheticDefect("dent", 6.3, 300.0, 0.008, 0.12, 35.0),
]


@pytest.fixture(scope="module")
def both():
    pipe = make_pipe_cloud(
        length_m=8.0, radius_m=0.1, defects=_DEFECTS, density_per_cm2=0.8, reach_m=0.6, seed=11
    )
    products = pipe.to_products()
    config = PipeslamConfig()
    whole = analyze(products, config)
    windowed = analyze_mission(products, config, window_m=3.0, overlap_m=1.0)
    return pipe, products, whole, windowed


def test_windowed_finds_the_same_anomalies(both):
    _, _, whole, windowed = both
    assert any("windows" in n for n in windowed.notes)
    wall = [a for a in whole.anomalies if a.kind != "end"]
    found = [a for a in windowed.anomalies if a.kind != "end"]
    assert [a.kind for a in found] == [a.kind for a in wall] == [d.kind for d in _DEFECTS]
    for a, b in zip(wall, found, strict=True):
        assert b.chainage_m == pytest.approx(a.chainage_m, abs=0.005)
        assert b.clock_deg == pytest.approx(a.clock_deg, abs=5.0)
        assert b.depth_m == pytest.approx(a.depth_m, abs=0.0005)


def test_windowed_per_point_results_match_the_whole_map(both):
    _, products, whole, windowed = both
    n = len(products.points_map)
    assert windowed.deviation_m.shape == windowed.anomalous.shape == (n,)
    finite = np.isfinite(whole.deviation_m)
    assert np.all(np.isfinite(windowed.deviation_m[finite]))
    d_dev = np.abs(windowed.deviation_m[finite] - whole.deviation_m[finite])
    # the wall noise is 3 mm: the windows' references agree to a small part of it
    assert np.percentile(d_dev, 99) < 3e-4
    d_s = np.abs(windowed.coords.chainage_m - whole.coords.chainage_m)
    assert np.max(d_s) < 0.005  # the chained offsets keep chainage global to a few mm
    assert np.mean(windowed.anomalous != whole.anomalous) < 0.01
    assert windowed.coords.station.max() < len(windowed.centerline.chainage_m)


def test_windowed_profile_and_diameter_match_the_whole_map(both):
    _, _, whole, windowed = both
    p, q = whole.profile, windowed.profile
    assert np.all(np.diff(q.chainage_m) > 0)
    assert abs(len(q.chainage_m) - len(p.chainage_m)) <= 2
    ok = np.isfinite(p.diameter_m)
    ref = np.interp(q.chainage_m, p.chainage_m[ok], p.diameter_m[ok])
    good = np.isfinite(q.diameter_m)
    assert np.nanmax(np.abs(q.diameter_m[good] - ref[good])) < 5e-4
    assert windowed.diameter_m == pytest.approx(whole.diameter_m, abs=5e-5)
    assert windowed.rmse_m == pytest.approx(whole.rmse_m, rel=0.02)
    assert windowed.grid.deviation_m.shape[1] == whole.grid.deviation_m.shape[1]
    assert abs(windowed.grid.deviation_m.shape[0] - whole.grid.deviation_m.shape[0]) <= 2
    s_cl = windowed.centerline.chainage_m
    assert np.all(np.diff(s_cl) > 0)


def test_point_order_does_not_matter(both):
    _, products, _, windowed = both
    order = np.argsort(products.point_pose_index, kind="stable")
    assert np.any(np.diff(products.point_pose_index) < 0)  # the fixture's points are unsorted
    sorted_products = dataclasses.replace(
        products,
        points_map=products.points_map[order],
        point_pose_index=products.point_pose_index[order],
    )
    again = analyze_mission(sorted_products, PipeslamConfig(), window_m=3.0, overlap_m=1.0)
    np.testing.assert_array_equal(again.deviation_m, windowed.deviation_m[order])
    assert [a.chainage_m for a in again.anomalies] == [a.chainage_m for a in windowed.anomalies]


def test_a_short_map_is_analysed_whole():
    pipe = make_pipe_cloud(length_m=2.0, radius_m=0.1, density_per_cm2=0.5, reach_m=0.5, seed=4)
    products, config = pipe.to_products(), PipeslamConfig()
    whole, short = analyze(products, config), analyze_mission(products, config)
    np.testing.assert_array_equal(short.deviation_m, whole.deviation_m)
    assert not any("windows" in n for n in short.notes)


def test_bad_windows_are_a_config_error():
    pipe = make_pipe_cloud(length_m=1.0, radius_m=0.1, density_per_cm2=0.3, seed=4)
    with pytest.raises(ConfigError, match="overlap_m < window_m"):
        analyze_mission(pipe.to_products(), PipeslamConfig(), window_m=1.0, overlap_m=2.0)


def test_a_window_that_cannot_be_analysed_is_left_out(both, monkeypatch):
    import pipeslam.analysis.windows as windows

    _, products, _, windowed = both
    real = windows.analyze

    def failing_middle(window, config):
        x0 = window.trajectory.positions[0, 0]
        if 1.5 < x0 < 2.5:  # the second window (core 3-6 m) starts at 2 m
            raise EstimationError("only 1 slices of 0.05 m hold 30 map points; cannot trace")
        return real(window, config)

    monkeypatch.setattr(windows, "analyze", failing_middle)
    partial = analyze_mission(products, PipeslamConfig(), window_m=3.0, overlap_m=1.0)
    assert any("not analysed: only 1 slices" in n for n in partial.notes)
    lost = np.isnan(partial.deviation_m) & np.isfinite(windowed.deviation_m)
    s = windowed.coords.chainage_m[lost]
    assert lost.any() and s.min() > 2.5 and s.max() < 6.7  # the middle core's points only
    kept = [a.kind for a in partial.anomalies if a.kind != "end"]
    assert kept == ["dent", "obstacle", "dent"]  # 1.6 m, 2.95 m (first core) and 6.3 m
    for a in partial.anomalies:  # the chainage after the gap is the path length's, within cm
        near = min(windowed.anomalies, key=lambda b: abs(b.chainage_m - a.chainage_m))
        assert a.chainage_m == pytest.approx(near.chainage_m, abs=0.02)

    monkeypatch.setattr(
        windows, "analyze", lambda *_: (_ for _ in ()).throw(EstimationError("no wall"))
    )
    with pytest.raises(EstimationError, match="no analysis window could be analysed: keyframes"):
        analyze_mission(products, PipeslamConfig(), window_m=3.0, overlap_m=1.0)
