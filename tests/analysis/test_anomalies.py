"""Anomalies on synthetic pipes with known defects: found where they are, as deep as they are."""

from __future__ import annotations

import numpy as np
import pytest

from pipeslam.analysis import analyze
from pipeslam.analysis.anomalies import label_wrapped
from pipeslam.analysis.joints import detect_joints
from pipeslam.analysis.synthetic import SyntheticDefect, make_pipe_cloud
from pipeslam.config import PipeslamConfig

DEFECTS = [
    SyntheticDefect("joint_gap", 0.8, 0.0, 0.008, 0.02, 360.0),
    SyntheticDefect("dent", 1.5, 90.0, 0.005, 0.20, 40.0),
    SyntheticDefect("dent", 2.4, 300.0, 0.012, 0.30, 50.0),
    SyntheticDefect("obstacle", 3.2, 200.0, 0.030, 0.08, 25.0),
    SyntheticDefect("deposit", 4.5, 180.0, 0.020, 1.00, 0.0),
    SyntheticDefect("dent", 5.6, 20.0, 0.008, 0.25, 35.0),
    SyntheticDefect("junction", 6.5, 90.0, 0.0, 0.0, 0.05),
]


def _wrap(a: float) -> float:
    return (a + 180.0) % 360.0 - 180.0


@pytest.fixture(scope="module")
def defective():
    pipe = make_pipe_cloud(length_m=7.5, radius_m=0.15, defects=DEFECTS, noise_m=0.003, seed=11)
    return pipe, analyze(pipe.to_products(), PipeslamConfig())


@pytest.mark.parametrize(
    "truth",
    [d for d in DEFECTS if d.kind in ("dent", "obstacle", "deposit")],
    ids=lambda d: f"{d.kind}@{d.chainage_m}",
)
def test_inward_defects_found_at_their_place_and_depth(defective, truth):
    _, analysis = defective
    match = [
        a
        for a in analysis.anomalies
        if a.kind == truth.kind and abs(a.chainage_m - truth.chainage_m) <= 0.05
    ]
    assert len(match) == 1, [(a.kind, round(a.chainage_m, 3)) for a in analysis.anomalies]
    a = match[0]
    assert abs(_wrap(a.clock_deg - truth.clock_deg)) <= 20.0
    assert a.depth_m == pytest.approx(truth.depth_m, abs=0.002)


def test_joint_gap_and_junction_found(defective):
    _, analysis = defective
    joints = [a for a in analysis.anomalies if a.kind == "joint_gap"]
    assert len(joints) == 1 and abs(joints[0].chainage_m - 0.8) <= 0.05
    assert joints[0].depth_m < 0  # outward
    junctions = [a for a in analysis.anomalies if a.kind == "junction"]
    assert len(junctions) == 1
    assert abs(junctions[0].chainage_m - 6.5) <= 0.05
    assert abs(_wrap(junctions[0].clock_deg - 90.0)) <= 20.0


def test_nothing_else_is_reported(defective):
    _, analysis = defective
    truth_s = np.array([d.chainage_m for d in DEFECTS])
    extra = [a for a in analysis.anomalies if np.min(np.abs(truth_s - a.chainage_m)) > 0.1]
    assert extra == []


def test_clean_straight_pipe_of_20_m_has_no_anomaly():
    pipe = make_pipe_cloud(length_m=20.0, radius_m=0.15, density_per_cm2=1.0, noise_m=0.003, seed=3)
    analysis = analyze(pipe.to_products(), PipeslamConfig())
    assert analysis.anomalies == []
    assert analysis.diameter_m == pytest.approx(0.30, abs=3e-4)


def test_bend_found_with_its_angle_and_inside():
    pipe = make_pipe_cloud(
        length_m=7.0,
        radius_m=0.15,
        bend_start_m=3.0,
        bend_angle_deg=45.0,
        bend_radius_m=1.0,
        density_per_cm2=1.5,
        seed=5,
    )
    analysis = analyze(pipe.to_products(), PipeslamConfig())
    bends = [a for a in analysis.anomalies if a.kind == "bend"]
    assert len(bends) == 1, analysis.anomalies
    b = bends[0]
    arc = np.radians(45.0) * 1.0
    assert b.chainage_m == pytest.approx(3.0 + arc / 2, abs=0.05)
    assert b.details["bend_angle_deg"] == pytest.approx(45.0, abs=1.5)
    assert b.details["bend_radius_m"] == pytest.approx(1.0, rel=0.2)
    assert abs(_wrap(b.clock_deg - 270.0)) <= 10.0  # a left turn: the inside is at 9 o'clock
    assert [a.kind for a in analysis.anomalies] == ["bend"]


def test_labels_join_across_the_clock_wrap():
    mask = np.zeros((5, 12), dtype=bool)
    mask[2, 0] = mask[2, 11] = True  # one patch split by 12 o'clock
    mask[3, 10] = True  # diagonal neighbour of [2, 11]
    mask[0, 5] = True  # a separate one
    labels, n = label_wrapped(mask)
    assert n == 2
    assert labels[2, 0] == labels[2, 11] == labels[3, 10] != labels[0, 5]
    assert labels[~mask].max() == 0


@pytest.mark.parametrize(
    ("length", "travel", "reach", "ends"),
    [(5.0, 2.0, 4.0, True), (7.0, 2.0, 4.0, False), (5.0, 1.0, 2.5, False)],
)
def test_open_end_only_where_the_view_stops_short_of_the_reach(length, travel, reach, ends):
    pipe = make_pipe_cloud(
        length_m=length, radius_m=0.15, density_per_cm2=1.0, travel_m=travel, reach_m=reach, seed=13
    )
    found = [a for a in analyze(pipe.to_products(), PipeslamConfig()).anomalies if a.kind == "end"]
    if ends:
        assert len(found) == 1 and found[0].chainage_m == pytest.approx(length, abs=0.05)
    else:
        assert found == []


def _near_biased_wall(rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    """A clean 6 m wall seen by poses every 0.1 m from 0.3 … 1.5 m behind each point; views
    nearer than 0.5 m put 30 % of their points 6 mm outward (the grazing bias).  A standstill
    at 2.6 m adds ten times the points of one near view on 2.90 … 2.92 m; a real 1 cm gap at
    4.50 m shows 40 % of its points 6 mm outward from every view."""
    s = np.concatenate([rng.uniform(0.0, 6.0, 240_000), rng.uniform(2.90, 2.92, 8_000)])
    pile = np.arange(len(s)) >= 240_000
    d = np.where(pile, s - 2.6, rng.uniform(0.3, 1.5, len(s)))
    view = np.round((s - d) / 0.1) * 0.1
    dev = rng.normal(0.0, 0.001, len(s))
    gap = (s >= 4.50) & (s < 4.51)
    outward = np.where(s - view < 0.5, rng.random(len(s)) < 0.3, False)
    outward |= gap & (rng.random(len(s)) < 0.4)
    dev[outward] -= 0.006
    return s, rng.uniform(0.0, 360.0, len(s)), dev, view


def _with_near_views(
    rng: np.random.Generator, wall: tuple[np.ndarray, ...], view_chainages: list[float], s_lo: float
) -> tuple[np.ndarray, ...]:
    """``wall`` (s, clock, dev, view) plus 750 points on ``s_lo`` … ``s_lo`` + 1 cm from each
    of the near poses at ``view_chainages``, 60 % of them 6 mm outward."""
    s, clock, dev, view = wall
    near_view = np.repeat(view_chainages, 750)
    s_near = rng.uniform(s_lo, s_lo + 0.01, len(near_view))
    dev_near = rng.normal(0.0, 0.001, len(near_view)) - 0.006 * (rng.random(len(near_view)) < 0.6)
    return (
        np.concatenate([s, s_near]),
        np.concatenate([clock, rng.uniform(0.0, 360.0, len(near_view))]),
        np.concatenate([dev, dev_near]),
        np.concatenate([view, near_view]),
    )


def test_a_standstill_pile_of_near_views_is_no_joint_a_gap_seen_from_many_is():
    cfg = PipeslamConfig().analysis
    s, clock, dev, view = _near_biased_wall(np.random.default_rng(3))
    by_share = detect_joints(s, clock, dev, 0.001, (0.0, 6.0), cfg)
    # the per-point share counts the pile: a false joint beside the real one
    assert sorted(round(j.chainage_m, 1) for j in by_share) == [2.9, 4.5]
    by_view = detect_joints(s, clock, dev, 0.001, (0.0, 6.0), cfg, view)
    assert len(by_view) == 1 and by_view[0].chainage_m == pytest.approx(4.505, abs=0.01)
    assert by_view[0].details["outward_excess"] >= cfg.joint_min_excess
    assert by_view[0].depth_m == pytest.approx(-0.006, abs=0.0015)


def test_a_pile_seen_by_one_view_where_the_survey_thins_is_no_joint():
    """On a map whose views overlap, a stretch only one standstill saw (here the survey's start:
    8000 points on 0.40 … 0.42 m, all from a pose at 0.0, 30 % of them 6 mm outward) is not
    judged by its point share, which alone would call it a joint; the real gap still is one."""
    cfg = PipeslamConfig().analysis
    rng = np.random.default_rng(5)
    s, clock, dev, view = _near_biased_wall(rng)
    keep = s >= 0.6
    s_pile = rng.uniform(0.40, 0.42, 8_000)
    dev_pile = rng.normal(0.0, 0.001, len(s_pile)) - 0.006 * (rng.random(len(s_pile)) < 0.3)
    s = np.concatenate([s[keep], s_pile])
    clock = np.concatenate([clock[keep], rng.uniform(0.0, 360.0, len(s_pile))])
    dev = np.concatenate([dev[keep], dev_pile])
    view = np.concatenate([view[keep], np.zeros(len(s_pile))])
    assert 0.4 in {
        round(j.chainage_m, 1) for j in detect_joints(s, clock, dev, 0.001, (0.0, 6.0), cfg)
    }
    found = detect_joints(s, clock, dev, 0.001, (0.0, 6.0), cfg, view)
    assert len(found) == 1 and found[0].chainage_m == pytest.approx(4.505, abs=0.01)


def test_an_excess_only_near_grazing_views_show_is_no_joint():
    """sewer-32's false joint at 9.06 m: its excess came only from views 0.2-0.45 m away, where
    the clean wall itself steps outward 10-20 % of the time, while every view from 0.5 m on saw
    no outward point there.  Here a robot creeping off a stop sees 3.70 … 3.71 m from four near
    poses (0.30-0.49 m, 750 points each), 60 % of those points outward against their 30 %
    rate: the view excess alone (0.42 there) called it a joint; the excess from the quiet
    distances (where the clean wall is not outward) does not, and the real gap, seen stepping
    out from every view, stays."""
    cfg = PipeslamConfig().analysis
    rng = np.random.default_rng(7)
    s, clock, dev, view = _with_near_views(rng, _near_biased_wall(rng), [3.22, 3.28, 3.34, 3.40], 3.70)
    found = detect_joints(s, clock, dev, 0.001, (0.0, 6.0), cfg, view)
    assert len(found) == 1 and found[0].chainage_m == pytest.approx(4.505, abs=0.01)
    assert found[0].details["quiet_excess"] >= 0.1


def test_far_views_cannot_see_into_a_gap_and_give_no_quiet_excess():
    """sewer-92's false joint at 9.09 m: near, grazing views gave its excess, and views
    2.2-2.5 m back gave its quiet excess by putting the clean wall outward at 0-90° of clock
    (their attitude error over the long lever).  A ray from d away meets the wall at slope R/d
    and reaches at most 4 cm · 0.15 / d into a 4 cm gap: past the 3 mm threshold only from
    d ≤ 2 m.  Here such far views (3 poses 2.1-3.3 m back, 20000 points each) put 2.20 … 2.21 m
    outward at 0-90°, four near views (0.30-0.48 m) put it outward all round: without the pipe's
    radius that is a joint, with it only the real gap at 4.50 m is."""
    cfg = PipeslamConfig().analysis
    rng = np.random.default_rng(9)
    s, clock, dev, view = _with_near_views(rng, _near_biased_wall(rng), [1.72, 1.78, 1.84, 1.90], 2.20)
    far_view = np.repeat([-0.3, -0.2, -0.1], 20_000)
    s_far = rng.uniform(2.0, 3.0, len(far_view))
    clock_far = rng.uniform(0.0, 360.0, len(far_view))
    dev_far = rng.normal(0.0, 0.001, len(far_view))
    dev_far[(s_far >= 2.20) & (s_far < 2.21) & (clock_far < 90.0)] -= 0.006
    s, view = np.concatenate([s, s_far]), np.concatenate([view, far_view])
    clock, dev = np.concatenate([clock, clock_far]), np.concatenate([dev, dev_far])
    unbounded = detect_joints(s, clock, dev, 0.001, (0.0, 6.0), cfg, view)
    assert sorted(round(j.chainage_m, 1) for j in unbounded) == [2.2, 4.5]
    found = detect_joints(s, clock, dev, 0.001, (0.0, 6.0), cfg, view, wall_radius_m=0.15)
    assert len(found) == 1 and found[0].chainage_m == pytest.approx(4.505, abs=0.01)
    assert found[0].details["quiet_excess"] >= 0.1


def _ring_wall(rng: np.random.Generator, gap_at: float | None) -> tuple[np.ndarray, ...]:
    """A laser ring's wall on 0 … 2 m: 1080 points per cm (rings of 360 every 3.3 mm, their
    chainage spread by the keyframes' speeds), σ = 0.25 mm.  A 4.5 mm × 4 mm sleeve gap at
    ``gap_at`` seen through the 30° cone: a ray meeting the wall's line at x from the gap's
    near edge runs on outward until the far face stops it, at the far edge's chainage and depth
    (4.5 mm − x)·tan 30° < 4 mm: the gap is seen shallower than it is (pirate-50's)."""
    s = rng.uniform(0.0, 2.0, 216_000)
    dev = rng.normal(0.0, 2.5e-4, len(s))
    if gap_at is not None:
        x = s - gap_at
        inside = (x >= 0.0) & (x < 0.0045)
        dev[inside] -= (0.0045 - x[inside]) * np.tan(np.radians(30.0))
        s[inside] = gap_at + 0.0045
    return s, rng.uniform(0.0, 360.0, len(s)), dev


def test_a_ring_sees_a_narrow_gap_shallower_than_it_is_and_still_finds_it():
    """The outward threshold is a noise level (3σ), not a depth: past detect_depth / 2 = 1.5 mm
    only 1.9 mm of the gap's 4.5 mm show (f = 0.19 < 0.25: missed, as on pirate-50); past
    3σ = 0.75 mm 3.2 mm do.  A clean ring wall gives no joint."""
    cfg = PipeslamConfig().analysis
    s, clock, dev = _ring_wall(np.random.default_rng(11), 1.203)
    found = detect_joints(s, clock, dev, 2.5e-4, (0.0, 2.0), cfg)
    assert len(found) == 1 and found[0].chainage_m == pytest.approx(1.2075, abs=0.01)
    assert found[0].details["outward_fraction"] >= cfg.joint_min_fraction
    s, clock, dev = _ring_wall(np.random.default_rng(12), None)
    assert detect_joints(s, clock, dev, 2.5e-4, (0.0, 2.0), cfg) == []
