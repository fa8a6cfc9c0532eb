"""Pass/fail at the issue's tolerances (5 cm, 20°, 2 mm; defects ≥ 5 mm) and attribution in eval.json."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from eval_fixtures import make_truth, report_from_truth, subsample, truth_document

from pipeslam.evaluation import evaluate_run, match_anomalies
from pipeslam.evaluation.anomalies import tolerance_check


def test_truth_against_itself_passes_with_the_required_counts() -> None:
    doc = truth_document(2.0)
    check = tolerance_check(match_anomalies(report_from_truth(doc)["anomalies"], doc["anomalies"]))
    assert check["passed"] is True and check["failures"] == []
    assert check["placed"] == {"required": 2, "passed": 2}  # the dent (10 mm) and the deposit
    assert check["found"] == {"required": 2, "passed": 2}  # the joint and the bend
    assert (check["chainage_tol_m"], check["clock_tol_deg"], check["depth_tol_m"]) == (
        0.05,
        20.0,
        0.002,
    )


def test_each_tolerance_fails_on_its_own_and_a_shallow_dent_is_not_required() -> None:
    doc = truth_document(2.0)
    doc["anomalies"].append(
        {"kind": "dent", "chainage_m": 0.2, "clock_deg": 90.0, "depth_m": 0.004, "length_m": 0.05}
    )
    reported = [
        # 7 cm off: matched at the generous 10 cm, beyond the 5 cm
        {"kind": "dent", "chainage_m": 0.57, "clock_deg": 350.0, "depth_m": 0.01},
        # within 5 cm but 25° off in clock (wrapping through 0°) and 3 mm too deep
        {"kind": "deposit", "chainage_m": 1.72, "clock_deg": 205.0, "depth_m": 0.023},
        {"kind": "bend", "chainage_m": 1.2, "clock_deg": 0.0, "depth_m": 0.0},
        {"kind": "obstacle", "chainage_m": 0.05, "clock_deg": 0.0, "depth_m": 0.03},
    ]
    scored = match_anomalies(reported, doc["anomalies"], 0.10)
    assert scored["matched"] == 3  # the shallow dent and the joint are missed at 10 cm
    check = tolerance_check(scored)
    assert check["passed"] is False and check["false"] == 1
    assert check["placed"] == {"required": 2, "passed": 0}
    assert check["found"] == {"required": 2, "passed": 1}
    reasons = {(f["kind"], f["true_chainage_m"]): f["reason"] for f in check["failures"]}
    assert reasons == {
        ("dent", 0.5): "chainage error +0.07 m beyond 0.05",
        ("deposit", 1.7): "clock error +25 deg beyond 20; depth error +0.003 m beyond 0.002",
        ("joint_gap", 0.9): "not found",
    }
    relaxed = tolerance_check(scored, chainage_tol_m=0.08, clock_tol_deg=30.0, depth_tol_m=0.004)
    assert relaxed["placed"] == {"required": 2, "passed": 2}


def test_eval_json_attributes_chainage_errors_or_says_why_not(
    write_truth: Callable[..., Path], write_run: Callable[..., Path]
) -> None:
    truth = make_truth()
    doc = truth_document(truth.distance_m)
    report = report_from_truth(doc)
    report["anomalies"][0]["chainage_m"] += 0.03  # the dent, 3 cm late
    run = write_run(subsample(truth, 10), report)
    res = evaluate_run(run, write_truth(truth, doc, name="no_line"))
    assert res["anomalies"]["trajectory_chainage_rmse_m"] is None
    assert any("no centerline, chainage errors not attributed" in n for n in res["notes"])
    assert res["anomalies"]["issue_check"]["passed"] is True  # 3 cm is within 5 cm
    # the true base rides on the axis here: the estimate is the truth, so the whole error is the analysis's
    xyz = truth.positions
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xyz, axis=0), axis=1))])
    doc["centerline"] = {"chainage_m": s.tolist(), "xyz": xyz.tolist()}
    res = evaluate_run(run, write_truth(truth, doc, name="with_line"))
    dent = next(m for m in res["anomalies"]["matches"] if m["kind"] == "dent")
    assert dent["trajectory_shift_m"] == pytest.approx(0.0, abs=1e-5)
    assert dent["residual_chainage_error_m"] == pytest.approx(0.03, abs=1e-5)
    assert res["anomalies"]["residual_chainage_rmse_m"] == pytest.approx(0.03 / 2.0, abs=1e-5)
    assert json.loads(json.dumps(res)) == res  # eval.json is plain JSON
