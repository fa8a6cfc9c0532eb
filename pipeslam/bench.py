"""Methods side by side on the same simulated missions: accuracy, speed, memory.

Each (scenario, seed) mission is simulated once; every method then runs on
it in a fresh child process (``spawn``), so that its wall time and peak
resident memory are its own, and is scored with :func:`pipeslam.evaluation.evaluate_run`.
"estimate s" is the estimator's own time (reading and estimating: what a
robot would run), from which the real-time factor (mission duration /
estimate time) follows; "run + report s" adds the analysis, the map files and
report.html.  The table ends with each method's ratios against the baselines of the same
run (APE and diameter error: smaller is better; a ratio below 1 means the
method beats that baseline).
"""

from __future__ import annotations

import json
import logging
import math
import multiprocessing as mp
import platform
import resource
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from pipeslam.errors import ConfigError, PipeslamError

__all__ = ["BENCH_METHODS", "BenchRow", "format_markdown", "run_bench"]

log = logging.getLogger(__name__)

#: name → (pipeline method, mode)
BENCH_METHODS: dict[str, tuple[str, str]] = {
    "odometry": ("odometry", "batch"),
    "kiss-icp": ("kiss-icp", "batch"),
    "two-step": ("two-step", "batch"),
    "pipeslam-batch": ("pipeslam", "batch"),
    "pipeslam-online": ("pipeslam", "online"),
}
BASELINES = ("odometry", "kiss-icp", "two-step")


@dataclass(slots=True)
class BenchRow:
    """One method on one mission."""

    scenario: str
    seed: int
    method: str
    ape_m: float = math.nan
    ape_cross_m: float = math.nan
    rpe_per_m: float = math.nan
    diameter_error_m: float = math.nan
    anomaly_f1: float = math.nan
    wall_s: float = math.nan
    estimate_s: float = math.nan
    realtime_factor: float = math.nan
    peak_rss_mb: float = math.nan
    note: str = ""


def _child(mission_dir: str, run_dir: str, method: str, mode: str, conn: Any) -> None:
    """Run one method in this (child) process and send back its scores."""
    try:
        from pipeslam.evaluation import evaluate_run
        from pipeslam.pipeline import resolve_config, run_mission

        config = resolve_config(Path(mission_dir))
        start = time.perf_counter()
        run_mission(Path(mission_dir), config, Path(run_dir), method=method, mode=mode)  # type: ignore[arg-type]
        wall = time.perf_counter() - start
        scores = evaluate_run(Path(run_dir), Path(mission_dir))
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
        estimate_s = json.loads((Path(run_dir) / "report.json").read_text()).get("runtime_s", math.nan)
        conn.send({"scores": scores, "wall_s": wall, "estimate_s": estimate_s, "peak_rss_mb": peak})
    except PipeslamError as err:
        conn.send({"error": str(err)})
    except Exception as err:
        conn.send({"error": f"{type(err).__name__}: {err}"})
    finally:
        conn.close()


def _get(d: dict[str, Any], *path: str) -> float:
    node: Any = d
    for key in path:
        if not isinstance(node, dict) or key not in node or node[key] is None:
            return math.nan
        node = node[key]
    return float(node)


def _row(scenario: str, seed: int, name: str, result: dict[str, Any], duration_s: float) -> BenchRow:
    row = BenchRow(scenario, seed, name)
    if "error" in result:
        row.note = result["error"]
        return row
    s = result["scores"]
    row.ape_m = _get(s, "trajectory", "ape_aligned", "rmse_m")
    row.ape_cross_m = _get(s, "trajectory", "ape_aligned", "cross_track_rmse_m")
    row.rpe_per_m = _get(s, "trajectory", "rpe", "rmse_m")
    row.diameter_error_m = abs(_get(s, "diameter", "error_m"))
    row.anomaly_f1 = _get(s, "anomalies", "f1")
    row.wall_s = result["wall_s"]
    row.estimate_s = float(result["estimate_s"] or math.nan)
    row.realtime_factor = duration_s / row.estimate_s if row.estimate_s > 0 else math.nan
    row.peak_rss_mb = result["peak_rss_mb"]
    return row


def run_bench(
    scenarios: list[str],
    methods: list[str],
    seeds: list[int],
    work_dir: Path,
    overrides: list[str] = (),  # type: ignore[assignment]
) -> list[BenchRow]:
    """Simulate each scenario per seed, run each method on it, score it."""
    from pipeslam.sim import load_scenario, write_simulation

    unknown = [m for m in methods if m not in BENCH_METHODS]
    if unknown:
        raise ConfigError(f"--methods: unknown {', '.join(unknown)}; expected some of {', '.join(BENCH_METHODS)}")
    ctx = mp.get_context("spawn")
    rows: list[BenchRow] = []
    for scenario_name in scenarios:
        scenario = load_scenario(scenario_name, list(overrides))
        for seed in seeds:
            mission_dir = work_dir / f"{Path(scenario_name).stem}-{seed}"
            write_simulation(scenario, mission_dir, seed=seed, fmt="ros1")
            truth = json.loads((mission_dir / "truth.json").read_text())
            duration = float(truth.get("duration_s", math.nan))
            for name in methods:
                method, mode = BENCH_METHODS[name]
                if method in ("kiss-icp", "two-step") and truth.get("sensor") != "lidar":
                    rows.append(BenchRow(Path(scenario_name).stem, seed, name, note="needs a LiDAR"))
                    continue
                log.info("bench: %s seed %d: %s", scenario_name, seed, name)
                parent, child = ctx.Pipe(duplex=False)
                proc = ctx.Process(target=_child, args=(str(mission_dir), str(mission_dir / f"run-{name}"), method, mode, child))
                proc.start()
                child.close()
                result = parent.recv() if parent.poll(None) else {"error": "no result"}
                proc.join()
                rows.append(_row(Path(scenario_name).stem, seed, name, result, duration))
    return rows


def _fmt(value: float, scale: float = 1.0, digits: int = 2) -> str:
    return "—" if not math.isfinite(value) else f"{value * scale:.{digits}f}"


def _ratio(num: float, den: float) -> str:
    return "—" if not (math.isfinite(num) and math.isfinite(den)) or den <= 0 else f"{num / den:.2f}"


def format_markdown(rows: list[BenchRow], command: str) -> str:
    """The benchmark table, the ratios against the baselines, and the machine."""
    lines = [
        f"Command: `{command}`",
        f"Machine: {platform.platform()}, Python {platform.python_version()}, "
        f"{mp.cpu_count()} cores; generated {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}.",
        "",
        "| scenario | seed | method | APE mm | cross-track mm | RPE mm/m | diameter err mm | anomaly F1 | estimate s | real-time × | run + report s | peak RSS MB | note |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r.scenario} | {r.seed} | {r.method} | {_fmt(r.ape_m, 1e3)} | {_fmt(r.ape_cross_m, 1e3)} | "
            f"{_fmt(r.rpe_per_m, 1e3)} | {_fmt(r.diameter_error_m, 1e3)} | {_fmt(r.anomaly_f1)} | "
            f"{_fmt(r.estimate_s, 1, 1)} | {_fmt(r.realtime_factor, 1, 1)} | {_fmt(r.wall_s, 1, 1)} | "
            f"{_fmt(r.peak_rss_mb, 1, 0)} | {r.note} |"
        )
    lines += ["", "Ratios of pipeslam against each baseline on the same mission (APE / diameter error; < 1 is better):", ""]
    lines += ["| scenario | seed | method | vs | APE ratio | diameter ratio |", "|---|---|---|---|---|---|"]
    by_key = {(r.scenario, r.seed, r.method): r for r in rows}
    for r in rows:
        if not r.method.startswith("pipeslam"):
            continue
        for base in BASELINES:
            b = by_key.get((r.scenario, r.seed, base))
            if b is None or b.note:
                continue
            lines.append(
                f"| {r.scenario} | {r.seed} | {r.method} | {base} | {_ratio(r.ape_m, b.ape_m)} | "
                f"{_ratio(r.diameter_error_m, b.diameter_error_m)} |"
            )
    return "\n".join(lines) + "\n"


def rows_as_dicts(rows: list[BenchRow]) -> list[dict[str, Any]]:
    return [asdict(r) for r in rows]
