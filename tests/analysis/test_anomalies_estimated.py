"""Anomalies found on an *estimated* run: a short simulated ring mission, estimated and analysed.

The mission (simulated once per session, ~200 ring frames) carries a joint gap, a box standing
on the invert and a smooth dent.  ``run_mission`` estimates the trajectory and map from the
bag and analyses them; ``report.json`` is scored against ``truth.json`` with the evaluation's
own one-to-one matching.  Tolerances are the issue's: chainage within 5 cm, clock within 20°,
depth within 2 mm, every defect found with its kind, nothing else reported.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from pipeslam.evaluation.anomalies import match_anomalies
from pipeslam.pipeline import resolve_config, run_mission

scenario = pytest.importorskip("pipeslam.sim.scenario")
output = pytest.importorskip("pipeslam.sim.output")

DEFECTS = [
    {
        "kind": "obstacle",
        "station_m": 0.95,
        "clock_deg": 170,
        "depth_m": 0.015,
        "length_m": 0.04,
        "width_deg": 60,
    },
    {
        "kind": "dent",
        "station_m": 1.35,
        "clock_deg": 60,
        "depth_m": 0.008,
        "length_m": 0.15,
        "width_deg": 50,
    },
]


def _scenario() -> object:
    """The PIRATE ring rig in a straight 118 mm pipe of 2 m: one sleeve gap, a box, a dent."""
    data = scenario.load_scenario("pirate").model_dump()
    data["pipe"]["pieces"] = [{"kind": "straight", "length_m": 2.0}]
    data["pipe"]["joints"] = [{"station_m": 0.6, "gap_m": 0.008, "gap_depth_m": 0.004}]
    data["pipe"]["anomalies"] = DEFECTS
    data["robot"].update(
        {"start_m": 0.25, "travel_m": 1.35, "speed_mps": 0.1, "stops": [], "standstill_s": 0.5}
    )
    return scenario.Scenario.model_validate(data)


@pytest.fixture(scope="session")
def estimated(tmp_path_factory) -> tuple[dict, dict]:
    root = tmp_path_factory.mktemp("estimated_run")
    mission = output.write_simulation(_scenario(), root / "mission", seed=17)
    run_mission(mission, resolve_config(mission), root / "run")
    truth = json.loads((Path(mission) / "truth.json").read_text())
    report = json.loads((root / "run" / "report.json").read_text())
    return truth, report


def test_every_defect_is_found_with_its_kind_place_clock_and_depth(estimated):
    truth, report = estimated
    scored = match_anomalies(report["anomalies"], truth["anomalies"], tol=0.05)
    assert scored["missed"] == [], scored["missed"]
    assert scored["false"] == [], scored["false"]
    assert scored["per_kind"]["obstacle"]["matched"] == 1
    assert scored["per_kind"]["dent"]["matched"] == 1
    assert scored["per_kind"]["joint_gap"]["matched"] == 1
    for m in scored["matches"]:
        assert abs(m["chainage_error_m"]) <= 0.05, m
        if m["kind"] in ("dent", "obstacle"):
            assert abs(m["clock_error_deg"]) <= 20.0, m
            assert abs(m["depth_error_m"]) <= 0.002, m
