"""`pipeslam run --mode online --realtime`: the mission replayed at sensor rate, latency reported."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from pipeslam.cli.app import main
from pipeslam.sim import load_scenario, write_simulation

SHORT = ["robot.travel_m=0.2", "robot.stops=[]", "robot.standstill_s=0.3", "robot.speed_mps=0.1"]


@pytest.fixture(scope="module")
def ring_mission(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("ring")
    write_simulation(load_scenario("pirate", SHORT), out, seed=9, fmt="ros1")
    return out


def test_realtime_replay_reports_keyframe_latency(ring_mission: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    assert main(["run", str(ring_mission), "--mode", "online", "--realtime", "--out", str(out)]) == 0
    report = json.loads((out / "report.json").read_text())
    notes = " ".join(report["notes"])
    assert "real-time replay: keyframe latency median" in notes
    assert "kept up" in notes or "fell behind" in notes
    duration = json.loads((ring_mission / "truth.json").read_text())["duration_s"]
    assert report["runtime_s"] >= 0.9 * duration  # it waited for the sensors


def test_realtime_needs_online_mode(ring_mission: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", str(ring_mission), "--realtime", "--out", str(tmp_path)]) == 2
    assert "--realtime replays the mission for --mode online only" in capsys.readouterr().err
