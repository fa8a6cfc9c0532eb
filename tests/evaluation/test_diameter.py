"""Diameter errors of the mission and of each straight piece, with the ±2σ coverage."""

from __future__ import annotations

import numpy as np
import pytest
from eval_fixtures import report_from_truth, truth_document

from pipeslam.evaluation import diameter_errors, piece_diameter_errors


def test_truth_against_itself_has_zero_diameter_error() -> None:
    doc = truth_document(2.0)
    res = diameter_errors(report_from_truth(doc), doc)
    assert res["error_m"] == pytest.approx(0.0, abs=1e-15)
    assert res["covered"] is True
    assert [p["index"] for p in res["pieces"]] == [0, 2]  # straight pieces only
    assert all(p["error_m"] == pytest.approx(0.0, abs=1e-15) for p in res["pieces"])
    assert res["pieces_rmse_m"] == pytest.approx(0.0, abs=1e-15)


def test_mission_diameter_error_and_coverage() -> None:
    doc = truth_document(2.0)
    report = report_from_truth(doc)
    report["diameter"] = {"value_m": 0.303, "sigma_m": 0.001, "precision_2sigma_m": 0.002}
    res = diameter_errors(report, doc)
    assert res["error_m"] == pytest.approx(0.003)
    assert res["covered"] is False
    report["diameter"]["precision_2sigma_m"] = 0.004
    assert diameter_errors(report, doc)["covered"] is True
    report["diameter"] = {"value_m": 0.303, "sigma_m": 0.0016}  # no 2σ key: twice sigma_m
    assert diameter_errors(report, doc)["precision_2sigma_m"] == pytest.approx(0.0032)
    assert diameter_errors(report, doc)["covered"] is True


def test_piece_takes_the_overlap_weighted_segments() -> None:
    pieces = [{"index": 0, "kind": "straight", "start_m": 0.0, "end_m": 1.0, "diameter_m": 0.30},
              {"index": 1, "kind": "straight", "start_m": 5.0, "end_m": 6.0, "diameter_m": 0.30}]
    segments = [
        {"kind": "straight", "start_m": -0.5, "end_m": 0.5, "diameter_m": 0.30, "sigma_m": 0.002},
        {"kind": "straight", "start_m": 0.5, "end_m": 1.2, "diameter_m": 0.32, "sigma_m": 0.002},
        {"kind": "bend", "start_m": 1.2, "end_m": 2.0, "diameter_m": 0.50, "sigma_m": 0.002},
    ]
    rows = piece_diameter_errors(segments, pieces)
    first, second = rows
    assert first["segments"] == [0, 1]
    assert first["diameter_m"] == pytest.approx(0.31)
    assert first["error_m"] == pytest.approx(0.01)
    # 2·sqrt(0.5²·σ² + 0.5²·σ²) / 1 m
    assert first["precision_2sigma_m"] == pytest.approx(2 * np.sqrt(0.5) * 0.002)
    assert first["covered"] is False
    assert second["segments"] == [] and second["diameter_m"] is None and second["covered"] is None


def test_a_segment_without_a_diameter_is_skipped_not_an_error(tmp_path) -> None:
    """A baseline's map may leave a stretch unmeasured: report.json carries null there."""
    import json

    from pipeslam.evaluation.inputs import read_json

    pieces = [{"index": 0, "kind": "straight", "start_m": 0.0, "end_m": 1.0, "diameter_m": 0.30}]
    segments = [
        {"kind": "straight", "start_m": -0.5, "end_m": 0.2, "diameter_m": None, "sigma_m": None},
        {"kind": "straight", "start_m": 0.2, "end_m": 1.0, "diameter_m": 0.301, "sigma_m": 0.001},
    ]
    (row,) = piece_diameter_errors(segments, pieces)
    assert row["diameter_m"] == pytest.approx(0.301)
    path = tmp_path / "report.json"
    path.write_text(json.dumps({"diameter": {}, "anomalies": [], "segments": segments}))
    assert read_json(path, {"diameter": "an object", "anomalies": "a list"})["segments"][0]["diameter_m"] is None
    segments[1]["diameter_m"] = "wide"
    path.write_text(json.dumps({"diameter": {}, "anomalies": [], "segments": segments}))
    with pytest.raises(Exception, match=r"segments\[1\] needs numbers start_m, end_m, diameter_m \(or null\)"):
        read_json(path, {"diameter": "an object", "anomalies": "a list"})
