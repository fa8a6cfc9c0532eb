"""Methods side by side on the same missions: accuracy, speed, memory.

Each (scenario, seed) mission is simulated once (or taken as it is from a
folder holding ``truth.json``, e.g. written by ``pipeslam simulate``); every
method then runs on it in a fresh child process (``spawn``), so that its wall
time and peak resident memory (``ru_maxrss``) are its own, and is scored with
:func:`pipeslam.evaluation.evaluate_run`.  "estimate s" is the estimator's
own time (reading and estimating: what a robot would run), and the
**real-time factor is mission duration / estimate s**; "run s" adds the
analysis, the map files and report.html (the whole ``run_mission``, in the
child after its imports: the interpreter's start and pipeslam's imports are
paid once per process and not counted), and the **whole-run real-time factors** are the
mission duration over that wall time and over its CPU time (``time.process_time``
of the child: steadier than wall time on a shared machine).

With several seeds per scenario a second table gives each method's mean over
the seeds (peak memory: the largest).  The ratios compare pipeslam with each
baseline on the same missions (of the means; APE and diameter error: smaller
is better, a ratio below 1 means pipeslam beats that baseline).
"""

from __future__ import annotations

import json
import logging
import math
import multiprocessing as mp
import os
import platform
import resource
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any

from pipeslam.errors import ConfigError, InputError, PipeslamError

__all__ = [
    "BENCH_METHODS",
    "BenchRow",
    "aggregate_rows",
    "format_markdown",
    "rows_as_dicts",
    "rows_from_dicts",
    "run_bench",
]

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
#: the scores averaged over seeds (peak memory takes the maximum)
_MEANS = (
    "ape_m",
    "ape_unaligned_m",
    "ape_cross_m",
    "rpe_per_m",
    "diameter_error_m",
    "anomaly_f1",
    "wall_s",
    "estimate_s",
    "realtime_factor",
    "run_cpu_s",
    "run_realtime_factor",
    "run_cpu_realtime_factor",
)


@dataclass(slots=True)
class BenchRow:
    """One method on one mission (or, aggregated, its mean over ``seeds`` missions)."""

    scenario: str
    seed: int
    method: str
    ape_m: float = math.nan
    ape_unaligned_m: float = math.nan
    ape_cross_m: float = math.nan
    rpe_per_m: float = math.nan
    diameter_error_m: float = math.nan
    anomaly_f1: float = math.nan
    wall_s: float = math.nan
    estimate_s: float = math.nan
    realtime_factor: float = math.nan
    run_cpu_s: float = math.nan
    run_realtime_factor: float = math.nan
    run_cpu_realtime_factor: float = math.nan
    peak_rss_mb: float = math.nan
    seeds: int = 1
    note: str = ""


def _child(mission_dir: str, run_dir: str, method: str, mode: str, conn: Any) -> None:
    """Run one method in this (child) process and send back its scores."""
    try:
        from pipeslam.evaluation import evaluate_run
        from pipeslam.pipeline import resolve_config, run_mission

        config = resolve_config(Path(mission_dir))
        start, cpu_start = time.perf_counter(), time.process_time()
        run_mission(Path(mission_dir), config, Path(run_dir), method=method, mode=mode)  # type: ignore[arg-type]
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu_start
        scores = evaluate_run(Path(run_dir), Path(mission_dir))
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
        estimate_s = json.loads((Path(run_dir) / "report.json").read_text()).get(
            "runtime_s", math.nan
        )
        conn.send(
            {"scores": scores, "wall_s": wall, "cpu_s": cpu, "estimate_s": estimate_s, "peak_rss_mb": peak}
        )
    except PipeslamError as err:
        conn.send({"error": str(err)})
    except Exception as err:  # a method's crash is a row's note, not the end of the benchmark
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


def _row(
    scenario: str, seed: int, name: str, result: dict[str, Any], duration_s: float
) -> BenchRow:
    row = BenchRow(scenario, seed, name)
    if "error" in result:
        row.note = result["error"]
        return row
    s = result["scores"]
    row.ape_m = _get(s, "trajectory", "ape_aligned", "rmse_m")
    row.ape_unaligned_m = _get(s, "trajectory", "ape_unaligned", "rmse_m")
    row.ape_cross_m = _get(s, "trajectory", "ape_aligned", "cross_track_rmse_m")
    row.rpe_per_m = _get(s, "trajectory", "rpe", "rmse_m")
    row.diameter_error_m = abs(_get(s, "diameter", "error_m"))
    row.anomaly_f1 = _get(s, "anomalies", "f1")
    row.wall_s = result["wall_s"]
    row.estimate_s = float(result["estimate_s"] or math.nan)
    row.realtime_factor = duration_s / row.estimate_s if row.estimate_s > 0 else math.nan
    row.run_cpu_s = float(result.get("cpu_s", math.nan))
    row.run_realtime_factor = duration_s / row.wall_s if row.wall_s > 0 else math.nan
    row.run_cpu_realtime_factor = duration_s / row.run_cpu_s if row.run_cpu_s > 0 else math.nan
    row.peak_rss_mb = result["peak_rss_mb"]
    return row


def _run_child(
    ctx: Any, mission_dir: Path, run_dir: Path, name: str, timeout_s: float | None
) -> dict[str, Any]:
    """One method on one mission in a spawned child; its result or an error."""
    method, mode = BENCH_METHODS[name]
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child, args=(str(mission_dir), str(run_dir), method, mode, child))
    proc.start()
    child.close()
    if parent.poll(timeout_s):
        result = parent.recv()
    else:
        proc.terminate()
        result = {"error": f"no result within {timeout_s:g} s" if timeout_s else "no result"}
    proc.join()
    return result


def _missions(
    scenarios: list[str],
    seeds: list[int],
    work_dir: Path,
    overrides: list[str],
    missions: list[Path],
) -> Iterator[tuple[Path, Path, str, int, dict[str, Any]]]:
    """(mission folder, folder for its runs, scenario name, seed, truth) of each simulated or given mission."""
    from pipeslam.sim import load_scenario, write_simulation

    for scenario_name in scenarios:
        scenario = load_scenario(scenario_name, overrides)
        for seed in seeds:
            mission_dir = work_dir / f"{Path(scenario_name).stem}-{seed}"
            write_simulation(scenario, mission_dir, seed=seed, fmt="ros1")
            truth = json.loads((mission_dir / "truth.json").read_text())
            yield mission_dir, mission_dir, Path(scenario_name).stem, seed, truth
    for given in map(Path, missions):
        if not (given / "truth.json").is_file():
            raise InputError(
                f"--missions {given}: no truth.json (a folder written by pipeslam simulate)"
            )
        truth = json.loads((given / "truth.json").read_text())
        yield (
            given,
            work_dir / given.name,
            str(truth.get("scenario", given.name)),
            int(truth.get("seed", -1)),
            truth,
        )


def run_bench(
    scenarios: list[str],
    methods: list[str],
    seeds: list[int],
    work_dir: Path,
    overrides: list[str] = (),  # type: ignore[assignment]
    *,
    missions: list[Path] = (),  # type: ignore[assignment]
    timeout_s: float | None = None,
) -> list[BenchRow]:
    """Run each method on each mission and score it; one row per (mission, method).

    ``scenarios`` are simulated once per seed into ``work_dir`` (with the
    scenario ``overrides``); ``missions`` are folders already holding a
    mission and its ``truth.json``, used as they are (read only: their runs
    go to ``work_dir/<folder name>/run-<method>``).  ``timeout_s`` bounds each method's run (its row then
    carries a note).  Raises :class:`ConfigError` for an unknown method.
    """
    unknown = [m for m in methods if m not in BENCH_METHODS]
    if unknown:
        raise ConfigError(
            f"--methods: unknown {', '.join(unknown)}; expected some of {', '.join(BENCH_METHODS)}"
        )
    ctx = mp.get_context("spawn")
    rows: list[BenchRow] = []
    found = _missions(scenarios, seeds, Path(work_dir), list(overrides), list(missions))
    for mission_dir, run_home, scenario, seed, truth in found:
        duration = float(truth.get("duration_s", math.nan))
        for name in methods:
            log.info("bench: %s seed %d: %s", scenario, seed, name)
            result = _run_child(ctx, mission_dir, run_home / f"run-{name}", name, timeout_s)
            rows.append(_row(scenario, seed, name, result, duration))
    return rows


def aggregate_rows(rows: list[BenchRow]) -> list[BenchRow]:
    """Per (scenario, method): the mean of each score over its scored seeds, the largest peak memory.

    ``seed`` is the first seed, ``seeds`` how many rows were scored; rows
    with a note (a failed run) are left out and their notes kept.
    """
    groups: dict[tuple[str, str], list[BenchRow]] = {}
    for r in rows:
        groups.setdefault((r.scenario, r.method), []).append(r)
    out = []
    for (scenario, method), group in groups.items():
        scored = [r for r in group if not r.note]
        notes = sorted({r.note for r in group if r.note})
        agg = BenchRow(
            scenario, min(r.seed for r in group), method, seeds=len(scored), note="; ".join(notes)
        )
        for name in _MEANS:
            values = [getattr(r, name) for r in scored if math.isfinite(getattr(r, name))]
            setattr(agg, name, sum(values) / len(values) if values else math.nan)
        peaks = [r.peak_rss_mb for r in scored if math.isfinite(r.peak_rss_mb)]
        agg.peak_rss_mb = max(peaks) if peaks else math.nan
        out.append(agg)
    return out


def _fmt(value: float, scale: float = 1.0, digits: int = 2) -> str:
    return "—" if not math.isfinite(value) else f"{value * scale:.{digits}f}"


def _ratio(num: float, den: float) -> str:
    return (
        "—" if not (math.isfinite(num) and math.isfinite(den)) or den <= 0 else f"{num / den:.2f}"
    )


_HEADER = (
    "| scenario | {seed} | method | APE aligned mm | APE unaligned mm | cross-track mm | RPE mm/m | "
    "diameter err mm | anomaly F1 | estimate s | RTF (duration / estimate s) | run s | run CPU s | "
    "RTF whole run wall / CPU | peak RSS MB | note |"
)


def _table(rows: list[BenchRow], seed_column: str) -> list[str]:
    lines = [_HEADER.format(seed=seed_column), "|" + "---|" * 16]
    for r in rows:
        seed = str(r.seed) if seed_column == "seed" else str(r.seeds)
        lines.append(
            f"| {r.scenario} | {seed} | {r.method} | {_fmt(r.ape_m, 1e3)} | {_fmt(r.ape_unaligned_m, 1e3)} | "
            f"{_fmt(r.ape_cross_m, 1e3)} | {_fmt(r.rpe_per_m, 1e3)} | {_fmt(r.diameter_error_m, 1e3)} | "
            f"{_fmt(r.anomaly_f1)} | {_fmt(r.estimate_s, 1, 1)} | {_fmt(r.realtime_factor, 1, 1)} | "
            f"{_fmt(r.wall_s, 1, 1)} | {_fmt(r.run_cpu_s, 1, 1)} | {_fmt(r.run_realtime_factor, 1, 1)} / "
            f"{_fmt(r.run_cpu_realtime_factor, 1, 1)} | {_fmt(r.peak_rss_mb, 1, 0)} | {r.note} |"
        )
    return lines


def format_markdown(rows: list[BenchRow], command: str) -> str:
    """The benchmark table (per mission, and the means over seeds), the ratios against the baselines, the machine."""
    load = os.getloadavg() if hasattr(os, "getloadavg") else (math.nan,) * 3
    lines = [
        f"Command: `{command}`",
        f"Machine: {platform.platform()}, Python {platform.python_version()}, "
        f"{mp.cpu_count()} cores, load average {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} (1 / 5 / 15 min) "
        f"at the end; generated {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}.",
        "",
        "Real-time factor = mission duration / estimate s (the estimator's own time, reading included); "
        "whole run = mission duration / run s (estimate, analysis, output files) and / run CPU s, "
        "each method timed in its own process after its imports (interpreter start and imports, "
        "paid once per process, are not counted).",
        "",
        *_table(rows, "seed"),
    ]
    means = aggregate_rows(rows)
    if any(r.seeds > 1 for r in means):
        lines += ["", "Mean over seeds (peak RSS: the largest):", "", *_table(means, "seeds")]
    lines += [
        "",
        "Ratios of pipeslam against each baseline on the same missions (APE / diameter error"
        + (", means over seeds" if any(r.seeds > 1 for r in means) else "")
        + "; < 1 is better):",
        "",
    ]
    lines += ["| scenario | method | vs | APE ratio | diameter ratio |", "|---|---|---|---|---|"]
    by_key = {(r.scenario, r.method): r for r in means}
    for r in means:
        if not r.method.startswith("pipeslam"):
            continue
        for base in BASELINES:
            b = by_key.get((r.scenario, base))
            if b is None or b.seeds == 0:
                continue
            lines.append(
                f"| {r.scenario} | {r.method} | {base} | {_ratio(r.ape_m, b.ape_m)} | "
                f"{_ratio(r.diameter_error_m, b.diameter_error_m)} |"
            )
    return "\n".join(lines) + "\n"


def rows_as_dicts(rows: list[BenchRow]) -> list[dict[str, Any]]:
    """The rows as plain dicts (for ``--json``)."""
    return [asdict(r) for r in rows]


def rows_from_dicts(items: list[dict[str, Any]]) -> list[BenchRow]:
    """Rows back from :func:`rows_as_dicts` (to re-render a saved run's table)."""
    names = {f.name for f in fields(BenchRow)}
    return [
        replace(BenchRow("", 0, ""), **{k: v for k, v in item.items() if k in names})
        for item in items
    ]
