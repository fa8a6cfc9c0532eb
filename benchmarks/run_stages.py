"""A whole batch ``pipeslam run`` split into its stages, with its real-time factor.

Run: ``.venv/bin/python benchmarks/run_stages.py MISSION OUT [--method M] [--mode batch|online] [--json FILE]``.

Times one :func:`pipeslam.pipeline.run_mission` in this process after the
imports (as ``pipeslam bench`` times a method: the interpreter's start and
the imports are paid once per process; their CPU time is printed apart),
stage by stage through its ``on_stage`` callback: *estimate* (reading, front
end, graph, batch solve, covariances), *analysis*, *outputs* (files and
report.html).  Each stage's wall time (``time.perf_counter``) and CPU time
(``time.process_time``, all threads) is printed with its ratio to the fixed
baseline workload of ``benchmarks/pipeline.py`` (the median of 5 runs, timed
right before the run), so that runs on a loaded machine can be compared as
ratios; the real-time factors are the mission's duration (``truth.json``,
else the trajectory's time span) over the whole run's wall and CPU time.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import platform
import time
from pathlib import Path

import numpy as np
from pipeline import baseline_workload  # benchmarks/pipeline.py, this script's neighbour

from pipeslam.io.atomic import write_json
from pipeslam.pipeline import resolve_config, run_mission
from pipeslam.products import RunProducts

_IMPORTS_CPU_S = time.process_time()  # interpreter start and imports, all of this process so far


def _baseline_s(repeats: int = 5) -> tuple[float, float]:
    """Median (wall, CPU) seconds of the baseline workload."""
    run = baseline_workload(0)
    run()
    times = []
    for _ in range(repeats):
        w, c = time.perf_counter(), time.process_time()
        run()
        times.append((time.perf_counter() - w, time.process_time() - c))
    wall, cpu = np.median(np.asarray(times), axis=0)
    return float(wall), float(cpu)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mission", type=Path)
    parser.add_argument("out", type=Path, help="the run's output folder")
    parser.add_argument("--method", default="pipeslam")
    parser.add_argument("--mode", default="batch", choices=("batch", "online"))
    parser.add_argument("--json", type=Path, help="also write the figures here")
    args = parser.parse_args(argv)

    base_wall, base_cpu = _baseline_s()
    config = resolve_config(args.mission)
    marks = [("start", time.perf_counter(), time.process_time())]

    def on_stage(name: str, _products: RunProducts) -> None:
        marks.append((name, time.perf_counter(), time.process_time()))

    products = run_mission(
        args.mission, config, args.out, method=args.method, mode=args.mode, on_stage=on_stage
    )
    truth = args.mission / "truth.json"
    t_ns = products.trajectory.t_ns
    duration = (
        float(json.loads(truth.read_text())["duration_s"])
        if truth.is_file()
        else float((t_ns[-1] - t_ns[0]) * 1e-9)
    )
    stages = {
        name: {"wall_s": w1 - w0, "cpu_s": c1 - c0}
        for (_, w0, c0), (name, w1, c1) in itertools.pairwise(marks)
    }
    wall = marks[-1][1] - marks[0][1]
    cpu = marks[-1][2] - marks[0][2]
    load = os.getloadavg()
    print(
        f"{args.mission}: duration {duration:.2f} s; imports {_IMPORTS_CPU_S:.2f} s CPU (not counted)"
    )
    print(f"baseline workload: {base_wall * 1e3:.1f} ms wall, {base_cpu * 1e3:.1f} ms CPU")
    print("| stage | wall s | CPU s | wall / baseline | CPU / baseline |")
    print("|---|---:|---:|---:|---:|")
    for name, t in [*stages.items(), ("whole run", {"wall_s": wall, "cpu_s": cpu})]:
        print(
            f"| {name} | {t['wall_s']:.2f} | {t['cpu_s']:.2f} | "
            f"{t['wall_s'] / base_wall:.1f} | {t['cpu_s'] / base_cpu:.1f} |"
        )
    print(
        f"real-time factor: {duration / wall:.2f} (wall), {duration / cpu:.2f} (CPU); "
        f"load average {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f}"
    )
    if args.json:
        write_json(
            args.json,
            {
                "mission": str(args.mission),
                "duration_s": duration,
                "imports_cpu_s": _IMPORTS_CPU_S,
                "baseline": {"wall_s": base_wall, "cpu_s": base_cpu},
                "stages": stages,
                "whole_run": {"wall_s": wall, "cpu_s": cpu},
                "realtime_factor": {"wall": duration / wall, "cpu": duration / cpu},
                "machine": f"{platform.platform()}, Python {platform.python_version()}, "
                f"{os.cpu_count()} cores",
                "load_average": list(load),
            },
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
