"""Anomaly matching: perfect, missed, false, kinds, clock wrap-around, Hungarian, ends."""

from __future__ import annotations

import pytest
from eval_fixtures import report_from_truth, truth_document

from pipeslam.evaluation import circular_difference_deg, match_anomalies


def test_truth_against_itself_is_perfect_and_ends_are_apart() -> None:
    doc = truth_document(2.0)
    res = match_anomalies(report_from_truth(doc)["anomalies"], doc["anomalies"], 0.10)
    assert (res["precision"], res["recall"], res["f1"]) == (1.0, 1.0, 1.0)
    assert res["true"] == res["matched"] == 4
    assert res["ends"]["count"] == 1
    assert res["missed"] == [] and res["false"] == []
    assert res["chainage_rmse_m"] == pytest.approx(0.0, abs=1e-12)
    assert all(m["clock_error_deg"] == pytest.approx(0.0) for m in res["matches"])


def test_missed_false_and_clock_wrap_around() -> None:
    doc = truth_document(2.0)
    reported = [
        {"kind": "dent", "chainage_m": 0.53, "clock_deg": 10.0, "depth_m": 0.012, "length_m": 0.05},
        {"kind": "joint_gap", "chainage_m": 0.9, "clock_deg": 0.0, "depth_m": 0.0, "length_m": 0.005},
        {"kind": "bend", "chainage_m": 1.25, "clock_deg": 0.0, "depth_m": 0.0, "length_m": 0.35},
        # an obstacle where the deposit is: a different kind, so false, and the deposit missed
        {"kind": "obstacle", "chainage_m": 1.7, "clock_deg": 180.0, "depth_m": 0.02, "length_m": 0.2},
    ]
    res = match_anomalies(reported, doc["anomalies"], 0.10)
    assert res["matched"] == 3 and res["true"] == 4 and res["reported"] == 4
    assert res["precision"] == pytest.approx(0.75)
    assert res["recall"] == pytest.approx(0.75)
    assert res["f1"] == pytest.approx(0.75)
    assert [a["kind"] for a in res["missed"]] == ["deposit"]
    assert [a["kind"] for a in res["false"]] == ["obstacle"]
    dent = next(m for m in res["matches"] if m["kind"] == "dent")
    assert dent["clock_error_deg"] == pytest.approx(20.0)  # 10° reported vs 350° true
    assert dent["chainage_error_m"] == pytest.approx(0.03)
    assert dent["depth_error_m"] == pytest.approx(0.002)
    bend = next(m for m in res["matches"] if m["kind"] == "bend")
    assert bend["length_error_m"] == pytest.approx(-0.05)
    assert res["per_kind"]["deposit"] == {"true": 1, "reported": 0, "matched": 0}


def test_outside_tolerance_is_not_a_match() -> None:
    truth = [{"kind": "dent", "chainage_m": 1.0}]
    assert match_anomalies([{"kind": "dent", "chainage_m": 1.11}], truth, 0.10)["matched"] == 0
    res = match_anomalies([{"kind": "dent", "chainage_m": 1.11}], truth, 0.20)
    assert res["matched"] == 1 and res["matches"][0]["clock_error_deg"] is None


def test_assignment_maximises_the_number_of_matches() -> None:
    # greedy nearest pairing would take 1.07 ↔ 1.08 and leave 1.15 unmatched
    truth = [{"kind": "dent", "chainage_m": 1.00}, {"kind": "dent", "chainage_m": 1.08}]
    reported = [{"kind": "dent", "chainage_m": 1.07}, {"kind": "dent", "chainage_m": 1.15}]
    res = match_anomalies(reported, truth, 0.10)
    assert res["matched"] == 2
    pairs = sorted((m["reported_chainage_m"], m["true_chainage_m"]) for m in res["matches"])
    assert pairs == [(1.07, 1.00), (1.15, 1.08)]


def test_ends_count_when_the_run_reports_ends() -> None:
    doc = truth_document(2.0)
    reported = [*report_from_truth(doc)["anomalies"], {"kind": "end", "chainage_m": 1.98}]
    res = match_anomalies(reported, doc["anomalies"], 0.10)
    assert res["ends"] is None
    assert res["true"] == res["matched"] == 5


def test_nothing_to_find_and_nothing_reported_is_perfect() -> None:
    res = match_anomalies([], [], 0.10)
    assert (res["precision"], res["recall"], res["f1"]) == (1.0, 1.0, 1.0)
    res = match_anomalies([], [{"kind": "dent", "chainage_m": 1.0}], 0.10)
    assert (res["recall"], res["f1"]) == (0.0, 0.0)


def test_circular_difference() -> None:
    assert circular_difference_deg(10.0, 350.0) == pytest.approx(20.0)
    assert circular_difference_deg(350.0, 10.0) == pytest.approx(-20.0)
    assert circular_difference_deg(90.0, 270.0) == pytest.approx(-180.0)
