"""How per-keyframe update time and peak memory grow with mission length.

Run: ``.venv/bin/python benchmarks/scaling.py [--scenario long] [--lengths 10 100 1000]
[--modes online batch] [--work DIR] [--timeout S] [--json FILE] [--figure docs/figures/scaling.png]``.

For each length L the scenario is simulated with ``pipeslam simulate SCENARIO
--set length_m=L`` (a child process; reused when ``--work`` already holds
it) and then run once per mode, each run in its own child process calling
what ``pipeslam run --mode MODE`` calls (:func:`pipeslam.pipeline.run_mission`,
whose ``on_stage`` hook marks each stage's end).  Each stage (estimate,
windowed analysis, output files) is timed (wall and CPU) and its own peak
memory recorded (``VmHWM``, reset at each stage's end); each analysis
window's wall and CPU time and point count are kept too.  From each run: the keyframes' update times (``RunProducts.keyframe_update_s``:
front end plus graph update per keyframe; in batch mode the final
whole-mission solve is not in them but in the estimate's runtime), their
median and 99th percentile, the estimate's runtime, the whole run's wall
time and the child's peak resident memory (``ru_maxrss`` from ``wait4``).
A run that fails is recorded with its error line, not hidden; one that runs
longer than ``--timeout`` seconds is killed and recorded as not finished,
with its peak memory up to then (``VmHWM``).  ``--table-from FILE...`` reprints
the table (and ``--figure``) of earlier ``--json`` files.

Wall times on a shared machine are inflated by other processes; the load
average is recorded before and after each run.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from pipeslam.errors import PipeslamError
from pipeslam.io.atomic import atomic_path, write_json

PIPESLAM = Path(sys.executable).with_name("pipeslam")


def _peak_rss_kib(pid: int) -> float:
    """The running process's peak resident memory so far (``VmHWM``), KiB; NaN if unreadable."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return float("nan")
    lines = [ln for ln in status.splitlines() if ln.startswith("VmHWM:")]
    return float(lines[0].split()[1]) if lines else float("nan")


def _child(cmd: list[str], timeout_s: float | None = None) -> dict[str, Any]:
    """Run ``cmd``; return its exit code, wall time, peak RSS (MiB) and last stderr line.

    With ``timeout_s`` the child is killed once it has run that long; its peak
    memory is then the ``VmHWM`` read just before the kill.
    """
    load = os.getloadavg()[0]
    start = time.perf_counter()
    timed_out, hwm_kib = False, float("nan")
    with tempfile.TemporaryFile() as err:
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err)
        while True:  # wait4 reaps the child and gives its own rusage (not RUSAGE_CHILDREN's max)
            pid, status, usage = os.wait4(proc.pid, os.WNOHANG if timeout_s else 0)
            if pid:
                break
            if time.perf_counter() - start > timeout_s:  # type: ignore[operator]
                hwm_kib, timed_out = _peak_rss_kib(proc.pid), True
                proc.kill()
            time.sleep(1.0)
        proc.returncode = returncode = os.waitstatus_to_exitcode(status)
        err.seek(0)
        lines = [ln for ln in err.read().decode(errors="replace").splitlines() if ln.strip()]
    row = {
        "returncode": returncode,
        "wall_s": time.perf_counter() - start,
        "peak_rss_mib": (hwm_kib if timed_out else usage.ru_maxrss) / 1024.0,  # Linux: KiB
        "loadavg_before": load,
        "loadavg_after": os.getloadavg()[0],
        "stderr_tail": lines[-1] if lines else "",
    }
    if timed_out:
        row["error"] = f"not finished: killed after {timeout_s:.0f} s (--timeout)"
    return row


def simulate(scenario: str, length_m: float, seed: int, folder: Path) -> dict[str, Any]:
    """Write the mission of ``length_m`` into ``folder`` unless it is already there."""
    if (folder / "truth.json").is_file():
        return {"reused": True}
    cmd = [str(PIPESLAM), "simulate", scenario, "--set", f"length_m={length_m:g}"]
    return _child([*cmd, "--out", str(folder), "--seed", str(seed)])


def _reset_peak_rss() -> bool:
    """Start a new ``VmHWM`` period (Linux ≥ 4.0: ``5`` into ``/proc/self/clear_refs``)."""
    try:
        Path("/proc/self/clear_refs").write_text("5")
    except OSError:
        return False
    return True


def worker(
    mission: Path, mode: str, out_dir: Path, result: Path, estimate_only: bool = False
) -> None:
    """In a child process: one ``pipeslam run`` (:func:`run_mission`), its figures written to ``result``.

    Each stage's peak resident memory is its own (``VmHWM``, reset as each
    stage ends); the run's peak is the largest of them.  The analysis windows'
    times (wall and CPU, from ``pipeslam.analysis.windows``' debug log) are
    kept per window.  With ``estimate_only`` the analysis and the output files
    are skipped (the per-keyframe figures come from the estimate alone).
    """
    import logging

    import pipeslam
    from pipeslam.pipeline import estimate, resolve_config, run_mission

    start = time.perf_counter()
    stages: dict[str, Any] = {"pipeslam_source": str(Path(pipeslam.__file__).parent)}
    windows: list[dict[str, Any]] = []

    class _Windows(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            a = record.args
            if isinstance(a, tuple) and len(a) == 8:
                windows.append({"points": a[3], "wall_s": a[6], "cpu_s": a[7]})

    win_log = logging.getLogger("pipeslam.analysis.windows")
    win_log.setLevel(logging.DEBUG)
    win_log.addHandler(_Windows())
    separate = _reset_peak_rss()
    marks = {"t": time.perf_counter(), "cpu": time.process_time()}

    def keyframe_figures(products: Any) -> dict[str, Any]:
        updates = np.asarray(
            products.keyframe_update_s if products.keyframe_update_s is not None else [],
            dtype=float,
        )
        cpu_s = getattr(products, "keyframe_cpu_s", None)  # absent in older snapshots
        cpu = np.asarray(cpu_s if cpu_s is not None else [], dtype=float)
        return {
            "keyframes": len(updates),
            "poses": len(products.trajectory),
            "distance_m": float(products.trajectory.distance_m),
            "update_median_ms": float(np.median(updates) * 1e3) if len(updates) else None,
            "update_p99_ms": float(np.percentile(updates, 99) * 1e3) if len(updates) else None,
            "update_max_ms": float(updates.max() * 1e3) if len(updates) else None,
            "update_sum_s": float(updates.sum()),
            "cpu_median_ms": float(np.median(cpu) * 1e3) if len(cpu) else None,
            "cpu_p99_ms": float(np.percentile(cpu, 99) * 1e3) if len(cpu) else None,
            "cpu_max_ms": float(cpu[1:].max() * 1e3) if len(cpu) > 1 else None,  # [0]: start-up
            "estimate_s": float(products.runtime_s),
            "points": len(products.points_map),
        }

    def on_stage(name: str, products: Any) -> None:
        """Time, CPU and own peak memory of the stage that just ended."""
        now, cpu = time.perf_counter(), time.process_time()
        if name == "estimate":
            stages.update(keyframe_figures(products))
        stages[f"{name}_wall_s"] = now - marks["t"]
        stages[f"{name}_cpu_s"] = cpu - marks["cpu"]
        stages[f"{name}_peak_rss_mib"] = _peak_rss_kib(os.getpid()) / 1024.0
        stages[f"{name}_end_rss_mib"] = _rss_kib() / 1024.0
        if name == "analysis":
            stages["analysis_s"], stages["analysis_windows"] = now - marks["t"], windows
        if name == "outputs":
            stages["outputs_s"] = now - marks["t"]
        stages["stage"] = name
        write_json(result, stages)  # a run killed later keeps what it measured so far
        if separate:
            _reset_peak_rss()
        marks.update(t=time.perf_counter(), cpu=time.process_time())

    try:
        config = resolve_config(mission)
        stages["estimate_only"] = estimate_only
        if estimate_only:
            on_stage("estimate", estimate(mission, config, mode=mode))  # type: ignore[arg-type]
        else:
            run_mission(mission, config, out_dir, mode=mode, on_stage=on_stage)  # type: ignore[arg-type]
    except PipeslamError as err:
        write_json(result, {"error": str(err), **stages})
        raise SystemExit(2) from err
    stages["run_s"] = time.perf_counter() - start
    peaks = [v for k, v in stages.items() if k.endswith("_peak_rss_mib")]
    stages["self_peak_rss_mib"] = (
        max(peaks) if separate and peaks else _peak_rss_kib(os.getpid()) / 1024.0
    )
    write_json(result, stages)


def _rss_kib() -> float:
    """This process's resident memory now (``VmRSS``), KiB."""
    lines = [
        ln for ln in Path("/proc/self/status").read_text().splitlines() if ln.startswith("VmRSS:")
    ]
    return float(lines[0].split()[1]) if lines else float("nan")


def run_one(
    mission: Path, mode: str, out_dir: Path, timeout_s: float | None, estimate_only: bool = False
) -> dict[str, Any]:
    """One run in a child process; its worker result merged with the child's usage."""
    result = out_dir.with_suffix(".json")
    result.unlink(missing_ok=True)
    cmd = [sys.executable, __file__, "--worker", str(mission), mode, str(out_dir), str(result)]
    cmd += ["estimate-only"] if estimate_only else []
    usage = _child(cmd, timeout_s)
    body = {} if not result.is_file() else json.loads(result.read_text())
    peaks = [v for k, v in body.items() if k.endswith("_peak_rss_mib") and v is not None]
    if peaks:  # each stage's own peak: wait4's (or VmHWM's) is only the last stage's
        usage["peak_rss_mib"] = max(usage["peak_rss_mib"], *peaks)
    if usage["returncode"] != 0 and "error" not in body and "error" not in usage:
        body["error"] = usage["stderr_tail"] or f"exit code {usage['returncode']}"
    return {**usage, **body}


def plot(rows: list[dict[str, Any]], path: Path, scenario: str) -> None:
    """Update time (median, p99) and peak memory against mission length, one line per mode.

    A failed or unfinished run has no update times; its peak memory (up to the
    failure) is drawn as a cross.
    """
    fig = Figure(figsize=(10, 4))
    ax_t, ax_m = fig.subplots(1, 2)
    for mode, colour in (("online", "tab:blue"), ("batch", "tab:orange")):
        mine = sorted((r for r in rows if r["mode"] == mode), key=lambda r: r["length_m"])
        ok = [r for r in mine if "error" not in r]
        failed = [r for r in mine if "error" in r]
        timed = [r for r in mine if r.get("update_median_ms") is not None]
        if timed:  # a run killed in its analysis still has its estimate's keyframe times
            L = [r["length_m"] for r in timed]
            for key, style, what in (
                ("update_median_ms", "o-", "wall median"),
                ("update_p99_ms", "s--", "wall p99"),
                ("cpu_median_ms", "^-", "CPU median"),
                ("cpu_p99_ms", "v:", "CPU p99"),
            ):
                if all(r.get(key) is not None for r in timed):
                    y = [r[key] for r in timed]
                    ax_t.plot(L, y, style, color=colour, label=f"{mode} {what}")
        if ok:
            ax_m.plot(
                [r["length_m"] for r in ok],
                [r["peak_rss_mib"] for r in ok],
                "o-",
                color=colour,
                label=mode,
            )
        if failed:
            ax_m.plot(
                [r["length_m"] for r in failed],
                [r["peak_rss_mib"] for r in failed],
                "x",
                color=colour,
                ms=10,
                mew=2,
                label=f"{mode} failed / unfinished (peak so far)",
            )
    for ax in (ax_t, ax_m):
        ax.set_xscale("log")
        ax.set_xlabel("mission length [m]")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    ax_t.axhline(100.0, color="grey", lw=0.8, ls="-.")
    ax_m.axhline(2048.0, color="grey", lw=0.8, ls="-.")
    ax_t.set_ylabel("per-keyframe update [ms] (wall; CPU of the thread)")
    ax_t.set_yscale("log")
    ax_m.set_ylabel("peak resident memory [MiB]")
    fig.suptitle(f"pipeslam run on scenario {scenario!r} by length (shared 2-core machine)")
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, format="png", dpi=100)


def markdown(rows: list[dict[str, Any]]) -> str:
    """The table of docs/benchmarks.md's Scaling section."""
    lines = [
        "| length | mode | keyframes | map points | update median | update p99 | CPU/kf median "
        "| CPU/kf p99 | estimate | analysis | whole run | peak RSS after estimate | peak RSS "
        "| peak RSS by stage: estimate / analysis / outputs | load avg |",
        "|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|",
    ]

    def opt(key: str, fmt: str) -> str:
        return fmt.format(r[key]) if r.get(key) is not None else "–"

    def by_stage(row: dict[str, Any]) -> str:
        """Each stage's own peak (MiB), where the run measured them separately."""
        if row.get("outputs_peak_rss_mib") is None and row.get("estimate_end_rss_mib") is None:
            return "–"
        keys = ("estimate", "analysis", "outputs")
        return " / ".join(
            f"{row[f'{k}_peak_rss_mib']:.0f}" if row.get(f"{k}_peak_rss_mib") is not None else "–"
            for k in keys
        )

    for r in rows:
        load = f"{r['loadavg_before']:.1f} → {r['loadavg_after']:.1f}"
        if "error" in r and r.get("keyframes") is None:
            first_paragraph = (
                r["error"].strip().split("\n\n")[0]
            )  # GTSAM's advice follows a blank line
            error = " ".join(first_paragraph.split()).replace("|", "/")
            lines.append(
                f"| {r['length_m']:g} m | {r['mode']} | failed: {error} | | | | | | | | "
                f"{r['wall_s']:.0f} s | {opt('estimate_peak_rss_mib', '{:.0f} MiB')} | "
                f"{r['peak_rss_mib']:.0f} MiB | {by_stage(r)} | {load} |"
            )
            continue
        mode = r["mode"] if "error" not in r else f"{r['mode']} ({r['error']}; peak so far)"
        lines.append(
            f"| {r['length_m']:g} m | {mode} | {r['keyframes']} | {opt('points', '{:,}')} | "
            f"{r['update_median_ms']:.1f} ms | {r['update_p99_ms']:.1f} ms | "
            f"{opt('cpu_median_ms', '{:.1f} ms')} | {opt('cpu_p99_ms', '{:.1f} ms')} | "
            f"{r['estimate_s']:.0f} s | {opt('analysis_s', '{:.0f} s')} | {r['wall_s']:.0f} s | "
            f"{opt('estimate_peak_rss_mib', '{:.0f} MiB')} | {r['peak_rss_mib']:.0f} MiB | "
            f"{by_stage(r)} | {load} |"
        )
    return "\n".join(lines)


def main() -> None:
    if len(sys.argv) in (6, 7) and sys.argv[1] == "--worker":
        only = sys.argv[6:] == ["estimate-only"]
        worker(Path(sys.argv[2]), sys.argv[3], Path(sys.argv[4]), Path(sys.argv[5]), only)
        return
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="long")
    parser.add_argument("--lengths", type=float, nargs="+", default=[10.0, 100.0])
    parser.add_argument(
        "--modes", nargs="+", default=["online", "batch"], choices=["online", "batch"]
    )
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument(
        "--work", type=Path, default=None, help="keep missions and runs here (reused)"
    )
    parser.add_argument("--json", type=Path, default=None, help="write all rows as JSON here")
    parser.add_argument(
        "--timeout", type=float, default=None, help="kill a run after this many seconds (recorded)"
    )
    parser.add_argument("--figure", type=Path, default=None, help="write the plot here (PNG)")
    parser.add_argument(
        "--table-from",
        type=Path,
        nargs="+",
        default=None,
        help="only print the table (and --figure) of earlier --json files, their runs in order",
    )
    parser.add_argument(
        "--label", default="", help="a note stored in the JSON (e.g. the commit run)"
    )
    parser.add_argument(
        "--estimate-only",
        action="store_true",
        help="skip the analysis and output files (per-keyframe timings of the estimate only)",
    )
    args = parser.parse_args()
    if args.table_from is not None:
        saved = [row for f in args.table_from for row in json.loads(f.read_text())["runs"]]
        print(markdown(saved))
        if args.figure is not None:
            plot(saved, args.figure, args.scenario)
        return
    work = args.work or Path(tempfile.mkdtemp(prefix="pipeslam_scaling_"))
    rows: list[dict[str, Any]] = []
    sims: dict[str, Any] = {}
    for length in args.lengths:
        mission = work / f"{args.scenario}-{length:g}m"
        sims[f"{length:g}"] = sim = simulate(args.scenario, length, args.seed, mission)
        if sim.get("returncode", 0) != 0:
            sys.stderr.write(f"simulate {length:g} m failed: {sim['stderr_tail']}\n")
            continue
        for mode in args.modes:
            row = {
                "length_m": length,
                "mode": mode,
                **run_one(
                    mission,
                    mode,
                    work / f"run-{length:g}m-{mode}",
                    args.timeout,
                    args.estimate_only,
                ),
            }
            rows.append(row)
            sys.stderr.write(
                f"{length:g} m {mode}: {row.get('error') or 'ok'} in {row['wall_s']:.0f} s\n"
            )
            if args.json is not None:  # after every run: a long study keeps what it measured
                write_json(
                    args.json,
                    {"label": args.label, "machine": _machine(), "simulate": sims, "runs": rows},
                )
            if args.figure is not None:
                plot(rows, args.figure, args.scenario)
    print(markdown(rows))


def _machine() -> dict[str, Any]:
    return {
        "nproc": os.cpu_count(),
        "python": platform.python_version(),
        "platform": platform.platform(),
    }


if __name__ == "__main__":
    main()
