"""`pipeslam bench` on a tiny mission: every method row, the ratios, honest peak memory."""

from __future__ import annotations

import math
from pathlib import Path

from pipeslam.bench import format_markdown, run_bench

SHORT = ["robot.travel_m=0.3", "robot.stops=[]", "robot.standstill_s=0.3", "robot.speed_mps=0.1"]


def test_bench_rows_and_ratios(tmp_path: Path) -> None:
    rows = run_bench(["pirate"], ["odometry", "pipeslam-batch", "two-step"], [5], tmp_path, SHORT)
    by_method = {r.method: r for r in rows}
    assert set(by_method) == {"odometry", "pipeslam-batch", "two-step"}
    assert by_method["two-step"].note == "needs a LiDAR"  # a ring mission
    for name in ("odometry", "pipeslam-batch"):
        row = by_method[name]
        assert row.note == "", row.note
        assert 0.0 <= row.ape_m < 0.05
        assert math.isfinite(row.diameter_error_m)
        assert row.realtime_factor > 0 and row.peak_rss_mb > 50  # a child process with numpy/gtsam loaded
    table = format_markdown(rows, "pipeslam bench (test)")
    assert "| pirate | 5 | pipeslam-batch | odometry |" in table
    assert (tmp_path / "pirate-5" / "run-odometry" / "trajectory.tum").is_file()
