"""No bend past the pipe's end: beyond it there is no pipe to turn."""

from __future__ import annotations

from pipeslam.analysis.anomalies import Anomaly
from pipeslam.analysis.bends import bends_within_pipe


def _bend(chainage_m: float) -> Anomaly:
    return Anomaly("bend", chainage_m, 0.0, 0.0, 0.5, 360.0, chainage_m - 0.25, chainage_m + 0.25,
                   {"bend_angle_deg": 24.0, "bend_radius_m": 1.2})


def test_a_bend_traced_past_the_end_is_dropped_and_one_before_it_kept() -> None:
    bends = [_bend(12.0), _bend(21.79)]
    kept = bends_within_pipe(bends, [21.71])
    assert [b.chainage_m for b in kept] == [12.0]


def test_without_an_end_every_bend_stays() -> None:
    bends = [_bend(3.0), _bend(30.0)]
    assert bends_within_pipe(bends, []) == bends
    assert bends_within_pipe(bends, [1.0, 40.0]) == bends  # the farthest end counts
