"""The surveyed span, bends and the dent/obstacle split on hand-made unrolled walls."""

from __future__ import annotations

import numpy as np
import pytest

from pipeslam.analysis.anomalies import (
    Anomaly,
    detect_wall_anomalies,
    survey_rows,
    survey_span,
    within_bend,
)
from pipeslam.analysis.deviation import wall_grid
from pipeslam.config import AnalysisConfig

STEP, CLOCK = 0.02, 5.0


def _wall(length_m: float, seed: int, bump=None, hide=None):
    """A grid of a clean wall (σ 0.3 mm per point), ``bump(s, clock) -> m`` inward, ``hide(s, clock) -> bool``."""
    rng = np.random.default_rng(seed)
    s, clock = np.meshgrid(
        np.arange(0.0, length_m, 0.004), np.arange(0.0, 360.0, 1.0), indexing="ij"
    )
    s, clock = s.ravel(), clock.ravel()
    dev = rng.normal(0.0, 3e-4, s.size) + (bump(s, clock) if bump else 0.0)
    keep = ~hide(s, clock) if hide else np.ones(s.size, dtype=bool)
    return wall_grid(s[keep], clock[keep], dev[keep], step_m=STEP, clock_step_deg=CLOCK)


def _hidden_half(s, clock):
    """The inner half of an 'elbow' from 1.4 to 1.8 m unseen (as a ring sensor's oblique sections leave it)."""
    return (s > 1.4) & (s < 1.8) & (clock > 180.0)


def test_a_half_seen_stretch_stays_inside_the_survey():
    grid = _wall(4.0, 1, hide=_hidden_half)
    first, last = survey_rows(grid)
    assert (first, last) == (0, grid.deviation_m.shape[0] - 1)
    lo, hi = survey_span(grid)
    assert lo == pytest.approx(0.0) and hi == pytest.approx(4.0, abs=STEP)


def test_a_stretch_with_no_wall_ends_the_survey_at_the_longer_side():
    grid = _wall(4.0, 2, hide=lambda s, c: (s > 1.0) & (s < 1.3))
    lo, hi = survey_span(grid)
    assert lo == pytest.approx(1.3, abs=STEP) and hi == pytest.approx(4.0, abs=STEP)


def _box(depth, s0, clock0, length, width):
    """Flat-topped box standing on the wall: vertical flanks."""
    return lambda s, c: depth * ((np.abs(s - s0) < length / 2) & (np.abs(c - clock0) < width / 2))


def _dent(depth, s0, clock0, length, width):
    """Raised-cosine dent (gentle flanks)."""

    def f(s, c):
        x, y = (s - s0) / (length / 2), (c - clock0) / (width / 2)
        inside = (np.abs(x) < 1) & (np.abs(y) < 1)
        return depth * inside * 0.25 * (1 + np.cos(np.pi * x)) * (1 + np.cos(np.pi * y))

    return f


@pytest.mark.parametrize(
    ("shape", "kind"),
    [
        (_box(0.015, 2.0, 100.0, 0.06, 40.0), "obstacle"),
        (_dent(0.015, 2.0, 100.0, 0.20, 40.0), "dent"),
    ],
    ids=["box", "dent"],
)
def test_steep_flanks_make_an_obstacle_gentle_ones_a_dent(shape, kind):
    grid = _wall(4.0, 3, bump=shape)
    found, _, _ = detect_wall_anomalies(grid, AnalysisConfig(), 3e-4, radius_m=0.15)
    assert [a.kind for a in found] == [kind]
    assert found[0].chainage_m == pytest.approx(2.0, abs=0.02)
    assert found[0].depth_m == pytest.approx(0.015, abs=0.002)


def test_nothing_is_reported_or_masked_inside_a_bend():
    grid = _wall(4.0, 4, bump=_dent(0.015, 1.6, 90.0, 0.2, 40.0), hide=_hidden_half)
    bend = Anomaly("bend", 1.6, 270.0, 0.0, 0.4, 0.0, 1.4, 1.8)
    found, flagged, _ = detect_wall_anomalies(grid, AnalysisConfig(), 3e-4, [bend], 0.15)
    assert found == [] and not flagged.any()
    # without the bend the same wall holds the dent and the hidden half (an outward hole)
    found, flagged, _ = detect_wall_anomalies(grid, AnalysisConfig(), 3e-4, [], 0.15)
    assert "dent" in [a.kind for a in found] and flagged.any()
    assert within_bend(1.25, [bend]) and not within_bend(1.15, [bend])


def test_a_far_wall_beyond_the_pipe_puts_the_end_where_the_pipe_wall_stops():
    """A manhole: the pipe's wall stops at 4 m, its far wall is seen 0.5 m further on."""
    rng = np.random.default_rng(5)
    s, clock = np.meshgrid(np.arange(0.0, 4.0, 0.004), np.arange(0.0, 360.0, 1.0), indexing="ij")
    s_far, clock_far = np.meshgrid(
        np.arange(4.5, 4.56, 0.004), np.arange(0.0, 360.0, 1.0), indexing="ij"
    )
    s = np.concatenate([s.ravel(), s_far.ravel()])
    clock = np.concatenate([clock.ravel(), clock_far.ravel()])
    dev = rng.normal(0.0, 3e-4, s.size) + np.where(s > 4.4, 0.05, 0.0)  # the far wall: inward
    grid = wall_grid(s, clock, dev, step_m=STEP, clock_step_deg=CLOCK)
    found, _, _ = detect_wall_anomalies(grid, AnalysisConfig(), 3e-4, radius_m=0.15)
    assert [a.kind for a in found] == ["end"]
    assert found[0].chainage_m == pytest.approx(4.0, abs=STEP)
