"""`pipeslam bench`: every method row on a tiny mission, given missions, the means over seeds, the ratios."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import pytest

from pipeslam.bench import (
    BenchRow,
    aggregate_rows,
    format_markdown,
    rows_as_dicts,
    rows_from_dicts,
    run_bench,
)
from pipeslam.errors import ConfigError, InputError

SHORT = ["robot.travel_m=0.3", "robot.stops=[]", "robot.standstill_s=0.3", "robot.speed_mps=0.1"]


def test_bench_rows_on_a_simulated_and_on_a_given_mission(tmp_path: Path) -> None:
    rows = run_bench(["pirate"], ["odometry", "pipeslam-batch"], [5], tmp_path / "work", SHORT)
    by_method = {r.method: r for r in rows}
    assert set(by_method) == {"odometry", "pipeslam-batch"}
    truth = json.loads((tmp_path / "work" / "pirate-5" / "truth.json").read_text())
    for row in rows:
        assert row.note == "", row.note
        assert (row.scenario, row.seed) == ("pirate", 5)
        assert (
            0.0 <= row.ape_m <= row.ape_unaligned_m + 1e-9 < 0.05
        )  # the aligned APE is the smaller
        assert math.isfinite(row.diameter_error_m)
        assert row.realtime_factor == pytest.approx(truth["duration_s"] / row.estimate_s)
        assert row.run_realtime_factor == pytest.approx(truth["duration_s"] / row.wall_s)
        assert row.run_cpu_realtime_factor == pytest.approx(truth["duration_s"] / row.run_cpu_s)
        assert row.estimate_s < row.wall_s and row.run_cpu_s > 0  # the whole run holds the estimate
        assert row.peak_rss_mb > 50  # a child process with numpy/gtsam loaded
    # the same mission given as a folder: read in place, its runs written to the work folder
    given = tmp_path / "given"
    shutil.copytree(tmp_path / "work" / "pirate-5", given, ignore=shutil.ignore_patterns("run-*"))
    again = run_bench([], ["odometry"], [], tmp_path / "work2", missions=[given])
    assert [(r.scenario, r.seed, r.method, r.note) for r in again] == [
        ("pirate", 5, "odometry", "")
    ]
    assert again[0].ape_m == pytest.approx(by_method["odometry"].ape_m, rel=1e-9)
    assert (tmp_path / "work2" / "given" / "run-odometry" / "trajectory.tum").is_file()
    assert not (given / "run-odometry").exists()


def test_bench_names_its_input_errors(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="--methods: unknown pipeslam-turbo"):
        run_bench(["pirate"], ["pipeslam-turbo"], [1], tmp_path)
    with pytest.raises(InputError, match=r"no truth\.json"):
        run_bench([], ["odometry"], [], tmp_path, missions=[tmp_path])


def _row(
    seed: int, method: str, ape: float, diameter: float, peak: float, note: str = ""
) -> BenchRow:
    return BenchRow(
        "s", seed, method, ape_m=ape, diameter_error_m=diameter, peak_rss_mb=peak, note=note
    )


def test_means_over_seeds_and_their_ratios() -> None:
    rows = [
        _row(1, "odometry", 0.004, 0.0010, 400.0),
        _row(2, "odometry", 0.008, 0.0030, 420.0),
        _row(1, "pipeslam-batch", 0.002, 0.0001, 500.0),
        _row(2, "pipeslam-batch", 0.004, 0.0003, 480.0),
        _row(3, "pipeslam-batch", math.nan, math.nan, math.nan, note="EstimationError: boom"),
    ]
    means = {r.method: r for r in aggregate_rows(rows)}
    assert means["odometry"].ape_m == pytest.approx(0.006)
    assert means["odometry"].peak_rss_mb == 420.0
    assert means["odometry"].seeds == 2 and means["odometry"].seed == 1
    pipeslam = means["pipeslam-batch"]
    assert (pipeslam.seeds, pipeslam.note) == (
        2,
        "EstimationError: boom",
    )  # the failed seed left out, named
    assert pipeslam.ape_m == pytest.approx(0.003) and pipeslam.diameter_error_m == pytest.approx(
        0.0002
    )
    table = format_markdown(rows, "pipeslam bench (test)")
    assert "RTF (duration / estimate s)" in table and "Mean over seeds" in table
    assert "RTF whole run wall / CPU" in table
    rows_1 = [line for line in table.splitlines() if line.startswith("| s | 1 | odometry |")]
    assert len(rows_1) == 1 and rows_1[0].count("|") == 17  # a column for every header cell
    assert "| s | pipeslam-batch | odometry | 0.50 | 0.10 |" in table  # 3/6 mm and 0.2/2 mm
    saved = json.dumps(rows_as_dicts(rows))
    assert json.dumps(rows_as_dicts(rows_from_dicts(json.loads(saved)))) == saved
