"""Segments follow the pipes: cut at joints and at ovality / diameter steps, one estimate per piece."""

from __future__ import annotations

import numpy as np
import pytest

from pipeslam.analysis.anomalies import Anomaly
from pipeslam.analysis.changes import change_points
from pipeslam.analysis.profile import Profile
from pipeslam.analysis.segments import Segment, build_segments, mission_diameter, residual_sums
from pipeslam.products import PieceEstimate


def _profile(s: np.ndarray, ovality: np.ndarray, diameter: np.ndarray) -> Profile:
    n = len(s)
    return Profile(
        chainage_m=s,
        diameter_m=diameter,
        diameter_sigma_m=np.full(n, 1e-4),
        ovality=ovality,
        min_diameter_m=diameter * (1 - ovality / 2),
        max_diameter_m=diameter * (1 + ovality / 2),
        capacity_loss=np.zeros(n),
        n_points=np.full(n, 500),
        in_bend=np.zeros(n),
    )


def _oval_pipe_profile(rng: np.random.Generator, length_m: float, oval_m: tuple[float, float]) -> Profile:
    """Slices every 0.1 m on 0 … ``length_m`` of a 300 mm pipe (σ 0.1 mm), 6 % oval between
    ``oval_m`` and 0.1 % elsewhere (σ 0.05 pp)."""
    s = np.arange(0.05, length_m, 0.1)
    oval = (s > oval_m[0]) & (s < oval_m[1])
    ovality = 0.001 + 0.06 * oval + rng.normal(0.0, 0.0005, len(s))
    return _profile(s, ovality, np.full(len(s), 0.3) + rng.normal(0.0, 1e-4, len(s)))


def _joint(chainage_m: float) -> Anomaly:
    """A 1 cm, 5 mm deep joint gap all round at ``chainage_m``."""
    return Anomaly("joint_gap", chainage_m, 0.0, -0.005, 0.01, 360.0, chainage_m - 0.005, chainage_m + 0.005)


def test_change_points_find_an_oval_pipe_and_nothing_in_noise():
    rng = np.random.default_rng(3)
    s = np.arange(0.05, 10.0, 0.1)
    ov = 0.002 + rng.normal(0.0, 0.0008, len(s))
    assert change_points(s, ov, min_slices=5, threshold=6.0, min_step=0.005) == []
    oval = (s > 4.0) & (s < 6.5)
    ov_step = ov + 0.06 * oval
    ov_step[20:22] += 0.02  # a dent's two disturbed slices: no pipe change
    cuts = change_points(s, ov_step, min_slices=5, threshold=6.0, min_step=0.005)
    assert cuts == [pytest.approx(4.0, abs=0.06), pytest.approx(6.5, abs=0.06)]


def _piece(index: int, start: float, end: float, radius: float = 0.15) -> PieceEstimate:
    return PieceEstimate(index, "straight", start, end, np.eye(4), radius, 2e-5)


def test_an_oval_pipe_inside_an_estimator_piece_gets_its_own_segment():
    """sewer-72's report said 2.8 % for a 6 % oval pipe: the estimator's piece spanned it
    and round pipe on both sides.  Cut at the steps, the oval part reads 6 %."""
    profile = _oval_pipe_profile(np.random.default_rng(4), 9.0, (3.5, 6.0))
    joint = _joint(1.0)
    pieces = [_piece(0, 0.0, 9.0)]
    segs, _, _ = build_segments(
        pieces, [joint], profile, None, np.zeros((0, 3)), np.zeros(0), np.zeros(0, bool), 3.0
    )
    edges = [(round(g.start_m, 2), round(g.end_m, 2)) for g in segs]
    assert edges == [(0.0, 1.0), (1.0, 3.5), (3.5, 6.0), (6.0, 9.0)]
    oval_seg = segs[2]
    assert oval_seg.ovality == pytest.approx(0.061, abs=0.003)
    assert all(g.ovality < 0.003 for g in segs if g is not oval_seg)
    assert all(g.diameter_m == 0.3 and g.source == "estimator" for g in segs)
    # the parts are one estimate: the mission diameter's σ is the piece's, not √4 smaller
    d, sigma = mission_diameter(segs)
    assert (d, sigma) == (pytest.approx(0.3), pytest.approx(4e-5))


def test_parts_of_one_piece_count_once_next_to_another_piece():
    parts = [
        Segment(0.0, 1.0, "straight", 0.300, 0.001, 0.0, "estimator", details={"piece_index": 0.0}),
        Segment(1.0, 2.0, "straight", 0.300, 0.001, 0.06, "estimator", details={"piece_index": 0.0}),
        Segment(2.0, 4.0, "straight", 0.302, 0.001, 0.0, "estimator", details={"piece_index": 1.0}),
    ]
    d, sigma = mission_diameter(parts)
    assert d == pytest.approx(0.301)
    assert sigma == pytest.approx(0.001 * np.sqrt(0.5))  # two independent halves of the length


def test_parts_of_one_piece_are_one_cylinder_in_the_rmse():
    """σ0 = √(Σe² / (n − 5m)): the parts of one estimator piece share its five parameters."""
    rng = np.random.default_rng(8)
    s = rng.uniform(0.0, 3.0, 600)
    phi = rng.uniform(0.0, 2 * np.pi, 600)
    radial = 0.15 + rng.normal(0.0, 0.001, 600)
    points = np.stack([s, radial * np.cos(phi), radial * np.sin(phi)], axis=1)
    axis = {"axis_point": np.zeros(3), "axis_direction": np.array([1.0, 0.0, 0.0])}
    parts = [
        Segment(a, b, "straight", 0.3, 1e-4, 0.0, "estimator", details={"piece_index": 0.0}, **axis)
        for a, b in ((0.0, 1.0), (1.0, 2.0))
    ]
    other = Segment(2.0, 3.0, "straight", 0.3, 1e-4, 0.0, "estimator", details={"piece_index": 1.0}, **axis)
    e2, n, m = residual_sums([*parts, other], points, s, np.ones(600, bool))
    assert (n, m) == (600, 2)
    assert np.sqrt(e2 / n) == pytest.approx(0.001, rel=0.1)


def test_an_oval_pipe_ending_near_a_piece_end_is_cut_where_it_ends():
    """The estimator's piece ends 0.25 m past the joint that ends the oval pipe (sewer-61):
    the joint still cuts, and the step found without it is placed at the joint, not 0.5 m
    before the piece's end where a five-slice minimum would put it."""
    profile = _oval_pipe_profile(np.random.default_rng(6), 5.0, (2.2, 4.7))
    joint = _joint(4.7)
    for features in ([joint], []):
        segs, _, _ = build_segments(
            [_piece(0, 0.0, 4.95)], features, profile, None, np.zeros((0, 3)), np.zeros(0), np.zeros(0, bool), 3.0
        )
        oval_seg = max(segs, key=lambda g: g.ovality)
        assert oval_seg.start_m == pytest.approx(2.2, abs=0.06)
        assert oval_seg.ovality == pytest.approx(0.061, abs=0.003)
    segs, _, _ = build_segments(
        [_piece(0, 0.0, 4.95)], [joint], profile, None, np.zeros((0, 3)), np.zeros(0), np.zeros(0, bool), 3.0
    )
    assert [round(g.end_m, 2) for g in segs] == [2.2, 4.7, 4.95]
