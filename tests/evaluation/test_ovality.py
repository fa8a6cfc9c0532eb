"""Ovality per true straight piece, from the profile and from the segments, in percentage points."""

from __future__ import annotations

import numpy as np
import pytest

from pipeslam.evaluation.ovality import ovality_errors

PIECES = [
    {"index": 0, "kind": "straight", "start_m": 0.0, "end_m": 2.0, "ovality": 0.0},
    {"index": 1, "kind": "straight", "start_m": 2.0, "end_m": 4.0, "ovality": 0.06},
    {"index": 2, "kind": "bend", "start_m": 4.0, "end_m": 4.5, "ovality": 0.0},
]


def _profile(ovality_of) -> dict[str, np.ndarray]:
    s = np.arange(0.05, 4.5, 0.1)
    return {"chainage_m": s, "ovality": np.array([ovality_of(x) for x in s]), "in_bend": (s > 4.0) * 1.0}


def test_the_oval_piece_is_scored_on_its_own_slices_not_averaged_with_its_neighbours() -> None:
    # slices at the joint (2.0 m) mix both pieces; the trimmed median ignores them
    prof = _profile(lambda s: 0.0605 if 2.0 < s < 4.0 else 0.002)
    prof["ovality"][np.argmin(np.abs(prof["chainage_m"] - 2.05))] = 0.03
    # one segment over both pieces (the estimator's piece): the mixed value the report shows
    segments = [{"start_m": 0.0, "end_m": 4.0, "kind": "straight", "ovality": 0.031}]
    res = ovality_errors(prof, segments, PIECES)
    assert [r["index"] for r in res["pieces"]] == [0, 1]
    oval = res["pieces"][1]
    assert oval["profile_error_pp"] == pytest.approx(0.05)
    assert oval["segment_error_pp"] == pytest.approx(-2.9)
    assert res["oval_max_error_pp"] == pytest.approx(0.05)
    assert res["passed"] is True
    assert res["pieces"][0]["profile_error_pp"] == pytest.approx(0.2)


def test_an_oval_piece_measured_wrong_or_not_at_all_fails() -> None:
    res = ovality_errors(_profile(lambda s: 0.055 if 2.0 < s < 4.0 else 0.0), [], PIECES)
    assert res["oval_max_error_pp"] == pytest.approx(0.5) and res["passed"] is False
    res = ovality_errors(None, [], PIECES)
    assert res["pieces"][1]["profile_ovality"] is None and res["passed"] is False


def test_a_mission_without_oval_pieces_is_not_judged() -> None:
    res = ovality_errors(_profile(lambda s: 0.001), [], PIECES[:1])
    assert res["passed"] is None and res["oval_max_error_pp"] is None
    assert res["pieces"][0]["true_ovality"] == 0.0
