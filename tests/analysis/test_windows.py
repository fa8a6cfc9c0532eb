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


def _deposit_across_a_core_boundary():
    """A 6.5 m pipe with a 0.6 m deposit centred on the core boundary (3 m) of 3 m windows."""
    pipe = make_pipe_cloud(
        length_m=6.5,
        radius_m=0.1,
        defects=[SyntheticDefect("deposit", 3.0, 180.0, 0.012, 0.6, 70.0)],
        density_per_cm2=0.5,
        reach_m=0.6,
        seed=11,
    )
    return pipe.to_products()


def test_an_anomaly_across_a_core_boundary_is_reported_once(monkeypatch):
    """Two windows that disagree on its middle (one 2 cm early, one 2 cm late) both keep it: merged."""
    import pipeslam.analysis.windows as windows

    products, config = _deposit_across_a_core_boundary(), PipeslamConfig()
    real = windows.analyze
    calls = []

    def disagreeing(window, cfg):
        a = real(window, cfg)
        shift = (-0.02, 0.02)[min(len(calls), 1)]
        calls.append(shift)
        moved = [
            dataclasses.replace(
                x, chainage_m=x.chainage_m + shift, start_m=x.start_m + shift, end_m=x.end_m + shift
            )
            for x in a.anomalies
        ]
        return dataclasses.replace(a, anomalies=moved)

    monkeypatch.setattr(windows, "analyze", disagreeing)
    found = analyze_mission(products, config, window_m=3.0, overlap_m=1.0)
    deposits = [a for a in found.anomalies if a.kind == "deposit"]
    assert len(deposits) == 1  # the middle-in-core rule kept both: 2.98 (first core), 3.02 (second)
    d = deposits[0]
    assert d.chainage_m == pytest.approx(3.0, abs=0.04)
    assert d.length_m == pytest.approx(0.6, abs=0.1)
    assert d.clock_deg == pytest.approx(180.0, abs=10.0)


def test_seam_merging_keeps_findings_that_are_not_one():
    from pipeslam.analysis.anomalies import Anomaly
    from pipeslam.analysis.windows import _Finding, _merge_seams

    def dent(s, clock, w, share=0.5, seen=(0.0, 10.0)):
        return _Finding(
            Anomaly("dent", s, clock, 0.01, 0.2, 30.0, s - 0.1, s + 0.1), w, share, seen
        )

    seam = [dent(3.0, 90.0, 0, 0.4), dent(3.02, 95.0, 1, 0.6)]
    merged = _merge_seams(seam, 0.02, 5.0)
    assert [(a.chainage_m, a.clock_deg) for a in merged] == [(3.02, 95.0)]  # the better-placed one
    opposite = [dent(3.0, 90.0, 0), dent(3.02, 270.0, 1)]  # two dents facing each other
    assert len(_merge_seams(opposite, 0.02, 5.0)) == 2
    same_window = [dent(3.0, 90.0, 1), dent(3.05, 90.0, 1)]  # one window found two
    assert len(_merge_seams(same_window, 0.02, 5.0)) == 2
    apart = [dent(3.0, 90.0, 0), dent(3.5, 90.0, 1)]
    assert len(_merge_seams(apart, 0.02, 5.0)) == 2
    cut = [dent(3.0, 90.0, 0, 0.7, seen=(0.0, 3.05)), dent(3.1, 92.0, 1, 0.3)]
    (one,) = _merge_seams(cut, 0.02, 5.0)  # the first window's view ends inside it: widened
    assert (one.start_m, one.end_m) == (2.9, 3.2)
    assert one.chainage_m == pytest.approx(3.05) and one.length_m == pytest.approx(0.3)


def test_each_window_gets_only_the_pieces_that_reach_into_it(both, monkeypatch):
    import pipeslam.analysis.windows as windows
    from pipeslam.products import PieceEstimate

    _, products, _, _ = both
    pieces = [  # 0.5 m pieces along x, the pipe's axis (chainage = x here)
        PieceEstimate(i, "straight", 0.5 * i, 0.5 * (i + 1), np.eye(4), 0.1, 1e-4)
        for i in range(16)
    ]
    seen = []

    def record(window, cfg):  # each window's pieces (global chainage), then no analysis
        x = window.trajectory.positions[:, 0]
        shift = x[0]  # the window's chainage 0 is its first pose
        seen.append((x[0], x[-1], {(p.start_m + shift, p.end_m + shift) for p in window.pieces}))
        raise EstimationError("skipped")

    monkeypatch.setattr(windows, "analyze", record)
    with pytest.raises(EstimationError, match="no analysis window could be analysed"):
        analyze_mission(
            dataclasses.replace(products, pieces=pieces),
            PipeslamConfig(),
            window_m=3.0,
            overlap_m=1.0,
        )
    assert len(seen) == 3
    for x0, x1, got in seen:  # the pieces within the overlap (1 m) of the window's poses
        want = {(p.start_m, p.end_m) for p in pieces if p.end_m >= x0 - 1 and p.start_m <= x1 + 1}
        assert 0 < len(want) < len(pieces)
        assert {(round(a, 6), round(b, 6)) for a, b in got} == want
