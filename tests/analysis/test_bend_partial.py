"""An elbow whose inner wall is hidden over its second half (a ring sensor's view of it).

Before, those partly seen slices had no axis fit, the axis bridged them with a
chord (25 mm off the arc on the simulator's 118 mm elbow) and the bend's
middle came out 27 mm early; the diameter profile spiked just after it.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.spatial import cKDTree

from pipeslam.analysis import analyze
from pipeslam.analysis.centerline import build_centerline
from pipeslam.analysis.synthetic import _axis, make_pipe_cloud
from pipeslam.config import PipeslamConfig

RADIUS, BEND_START, BEND_RADIUS = 0.059, 1.35, 0.177
ARC = BEND_RADIUS * np.pi / 2


@pytest.fixture(scope="module")
def elbow():
    pipe = make_pipe_cloud(
        length_m=3.2,
        radius_m=RADIUS,
        bend_start_m=BEND_START,
        bend_angle_deg=90.0,
        bend_radius_m=BEND_RADIUS,
        density_per_cm2=4.0,
        noise_m=0.002,
        outlier_fraction=0.0,
        seed=3,
    )
    p = pipe.points_map
    # the left turn's centre of curvature is (BEND_START, BEND_RADIUS); u = the arc's angle
    rel = p[:, :2] - np.array([BEND_START, BEND_RADIUS])
    u = np.arctan2(rel[:, 0], -rel[:, 1])
    hidden = (np.linalg.norm(rel, axis=1) < BEND_RADIUS) & (u > np.pi / 4) & (u < np.pi / 2)
    return dataclasses.replace(pipe, points_map=p[~hidden]), hidden.mean()


def _off_axis_m(stations: np.ndarray) -> np.ndarray:
    s = np.linspace(-1.0, 4.0, 50001)
    true_axis, _ = _axis(s, BEND_START, np.pi / 2, BEND_RADIUS)
    return cKDTree(true_axis).query(stations)[0]


def test_axis_follows_the_elbow_where_its_inner_wall_is_hidden(elbow):
    pipe, hidden_share = elbow
    assert 0.01 < hidden_share < 0.05  # the inner half of a quarter of the arc
    cl = build_centerline(pipe.positions_map, pipe.points_map)
    near_bend = (cl.chainage_m > BEND_START - 0.2) & (cl.chainage_m < BEND_START + ARC + 0.2)
    # bridged by a chord the axis was 23 mm off here; fully seen, this elbow's trace is 3 mm off
    assert _off_axis_m(cl.points_map[near_bend]).max() < 0.010


def test_bend_middle_on_the_arc_and_profile_masked_inside(elbow):
    pipe, _ = elbow
    analysis = analyze(pipe.to_products(), PipeslamConfig())
    bends = [a for a in analysis.anomalies if a.kind == "bend"]
    assert len(bends) == 1, analysis.anomalies
    assert bends[0].chainage_m == pytest.approx(BEND_START + ARC / 2, abs=0.01)
    assert bends[0].details["bend_angle_deg"] == pytest.approx(90.0, abs=2.0)
    prof = analysis.profile
    lo, hi = prof.chainage_m - 0.05, prof.chainage_m + 0.05
    overlaps = (hi > bends[0].start_m) & (lo < bends[0].end_m)
    assert np.array_equal(prof.in_bend == 1.0, overlaps)
    assert np.isnan(prof.diameter_m[overlaps]).all() and np.isnan(prof.ovality[overlaps]).all()
    straight = ~overlaps & np.isfinite(prof.diameter_m)
    assert straight.sum() >= 15
    assert np.abs(prof.diameter_m[straight] - 2 * RADIUS).max() < 0.001
