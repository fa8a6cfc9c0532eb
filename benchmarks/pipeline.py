"""Milliseconds of pipeslam's stages, each as a ratio to a fixed numpy workload timed alongside.

Run: ``.venv/bin/python benchmarks/pipeline.py [--repeats 7] [--seed 1] [--json FILE]``.

Simulates two short missions once into a temporary folder (fixed seed): a
LiDAR one (``--lidar-scenario``, default ``demo``) and a laser-ring one
(``--ring-scenario``, default ``pirate``), each cut to ``--travel`` metres.
Then it times, in one process:

* the **baseline**: sorting 2e6 float64 plus a 400×400 matmul;
* **reading**: decoding every LiDAR scan / ring frame of the bags through
  :func:`pipeslam.io.open_mission` (per message);
* **LiDAR preprocessing**: :func:`pipeslam.frontend.lidar_preprocess.preprocess_scan` (per scan);
* **registration**: :func:`pipeslam.frontend.registration.register` of one LiDAR
  keyframe's wall points onto the previous keyframe's, from the true relative pose;
* **graph update**: one keyframe (a between factor) into
  :class:`pipeslam.estimation.smoother.OnlineSmoother` with a full lag window;
* **PipeSlam keyframe**: the median of ``RunProducts.keyframe_update_s`` of an
  online :class:`pipeslam.estimation.slam.PipeSlam` over each mission (front end
  and graph, per keyframe);
* **cylinder fit**: :func:`pipeslam.cylinder.fit_cylinder` on 5000 noisy points
  (RANSAC start included);
* **ring frame**: :meth:`pipeslam.frontend.ring.RingFrontend.process` (per frame).

Each stage reports the median over its repeats (or items) in ms, wall and
CPU (``time.process_time``, all threads of this process), and each divided by
the baseline's median timed right before the stage: a ratio meant to stay put
across machines, so a change's effect on speed shows as a change of ratio.
On a shared machine other processes inflate wall times (the baseline's too,
unevenly); CPU ratios are the steadier ones there.  The PipeSlam keyframe rows
have wall time only (``keyframe_update_s``).
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import gtsam
import numpy as np
from gtsam.symbol_shorthand import X

from pipeslam.config import PipeslamConfig
from pipeslam.cylinder import fit_cylinder
from pipeslam.estimation.slam import PipeSlam
from pipeslam.estimation.smoother import OnlineSmoother
from pipeslam.frontend.lidar import LidarFrontend
from pipeslam.frontend.lidar_preprocess import preprocess_scan
from pipeslam.frontend.registration import register
from pipeslam.frontend.ring import RingFrontend
from pipeslam.geometry import invert
from pipeslam.io import open_mission
from pipeslam.io.atomic import write_json
from pipeslam.pipeline import resolve_config
from pipeslam.sim import load_scenario, simulate_mission, write_simulation
from pipeslam.types import LidarScan, Message, RingFrame, Role


def _clock() -> np.ndarray:
    """Wall and CPU time of this process now, s: ``[perf_counter, process_time]``."""
    return np.array([time.perf_counter(), time.process_time()])


def _median_ms(durations: list[np.ndarray]) -> np.ndarray:
    """Median ``[wall, cpu]`` in ms of (wall, cpu) durations in s."""
    return np.median(np.asarray(durations), axis=0) * 1e3


def _ms(fn: Callable[[], Any], repeats: int) -> np.ndarray:
    """Median ``[wall, cpu]`` ms of ``fn()`` over ``repeats`` calls after one warm-up call."""
    fn()
    durations = []
    for _ in range(repeats):
        start = _clock()
        fn()
        durations.append(_clock() - start)
    return _median_ms(durations)


def _ms_each(fn: Callable[[Any], Any], items: Iterable[Any]) -> np.ndarray:
    """Median ``[wall, cpu]`` ms of ``fn(item)`` over the items, in order (stateful stages keep their state)."""
    durations = []
    for item in items:
        start = _clock()
        fn(item)
        durations.append(_clock() - start)
    return _median_ms(durations)


def baseline_workload(seed: int) -> Callable[[], None]:
    """The reference workload: sort 2e6 float64 and multiply two 400×400 matrices."""
    rng = np.random.default_rng(seed)
    values, matrix = rng.random(2_000_000), rng.random((400, 400))

    def run() -> None:
        np.sort(values)
        matrix @ matrix

    return run


def _simulate(
    name: str, travel_m: float, seed: int, out: Path
) -> tuple[Path, PipeslamConfig, list[Message], Any]:
    """Write one shortened mission; return its folder, config, decoded messages and the simulator."""
    overrides = [f"robot.travel_m={travel_m}", "robot.stops=[]", "robot.standstill_s=0.5"]
    scenario = load_scenario(name, overrides)
    folder = write_simulation(scenario, out / name, seed=seed, fmt="ros1")
    config = resolve_config(folder)
    with open_mission(folder, config) as mission:
        messages = list(mission.messages())
    return folder, config, messages, simulate_mission(scenario, seed)


def _read_ms(folder: Path, config: PipeslamConfig, role: Role, repeats: int) -> np.ndarray:
    """Median ``[wall, cpu]`` ms per decoded message of ``role`` over ``repeats`` full passes over the bag."""
    counts: list[int] = []

    def decode() -> None:
        with open_mission(folder, config) as mission:
            counts.append(sum(1 for _ in mission.messages({role})))

    return _ms(decode, repeats) / max(counts[-1], 1)


def _slam_keyframe_ms(
    messages: list[Message], config: PipeslamConfig, sensor: str
) -> tuple[np.ndarray, int]:
    """Median per-keyframe update ms of an online PipeSlam over ``messages`` (wall; CPU NaN: not
    recorded), and the keyframe count."""
    slam = PipeSlam(config, "online", sensor)
    for msg in messages:
        slam.feed(msg)
    updates = slam.finish().keyframe_update_s
    if updates is None or not len(updates):
        return np.array([np.nan, np.nan]), 0
    return np.array([np.median(updates) * 1e3, np.nan]), len(updates)


def _smoother_ms(config: PipeslamConfig, repeats: int, seed: int) -> np.ndarray:
    """Median ``[wall, cpu]`` ms of one keyframe (a between factor, keyframe_distance_m steps) into a full-lag OnlineSmoother."""
    step = config.estimator.keyframe_distance_m
    lag = config.estimator.online_lag_m
    smoother = OnlineSmoother(lag)
    rng = np.random.default_rng(seed)
    noise = gtsam.noiseModel.Diagonal.Sigmas(np.array([1e-3, 1e-3, 1e-3, 1e-3, 1e-3, 1e-3]))
    first = gtsam.NonlinearFactorGraph()
    first.add(gtsam.PriorFactorPose3(X(0), gtsam.Pose3(), noise))
    values = gtsam.Values()
    values.insert(X(0), gtsam.Pose3())
    smoother.add(first, values, {X(0): 0.0})
    warmup = int(np.ceil(lag / step)) + 5
    durations = []
    for k in range(1, warmup + repeats + 1):
        delta = gtsam.Pose3(gtsam.Rot3.Expmap(rng.normal(0, 1e-3, 3)), np.array([step, 0.0, 0.0]))
        graph = gtsam.NonlinearFactorGraph()
        graph.add(gtsam.BetweenFactorPose3(X(k - 1), X(k), delta, noise))
        initial = gtsam.Values()
        initial.insert(X(k), smoother.current().atPose3(X(k - 1)).compose(delta))
        start = _clock()
        smoother.add(graph, initial, {X(k): k * step})
        if k > warmup:
            durations.append(_clock() - start)
    return _median_ms(durations)


def _cylinder_points(n: int, seed: int) -> np.ndarray:
    """``n`` points on a 0.15 m radius, 1 m long cylinder with a tilted axis and 1 mm radial noise."""
    rng = np.random.default_rng(seed)
    theta, s = rng.uniform(0, 2 * np.pi, n), rng.uniform(0, 1.0, n)
    r = 0.15 + rng.normal(0.0, 1e-3, n)
    local = np.column_stack([s, r * np.cos(theta), r * np.sin(theta)])
    R = gtsam.Rot3.RzRyRx(0.1, -0.2, 0.3).matrix()
    return local @ R.T + np.array([0.5, -0.2, 0.1])


def run_benchmark(args: argparse.Namespace) -> dict[str, Any]:
    """Simulate the inputs, time every stage; returns the JSON-ready result.

    The baseline is timed again right before each stage and the stage's ratio
    is taken to that neighbouring baseline, so a change of machine load during
    the run moves both together.
    """
    load_before = os.getloadavg()
    baseline = baseline_workload(args.seed)
    rows: list[dict[str, Any]] = []

    def stage(name: str, timed: Callable[[], tuple[np.ndarray, int]]) -> None:
        base = _ms(baseline, args.repeats)
        ms, samples = timed()
        row = {"stage": name, "samples": samples}
        for i, clock in enumerate(("wall", "cpu")):
            row |= {f"{clock}_ms": float(ms[i]), f"baseline_{clock}_ms": float(base[i])}
            row[f"{clock}_ratio"] = float(ms[i] / base[i])
        rows.append(row)

    with tempfile.TemporaryDirectory(prefix="pipeslam_bench_") as tmp:
        lidar_dir, lidar_cfg, lidar_msgs, lidar_sim = _simulate(
            args.lidar_scenario, args.travel, args.seed, Path(tmp)
        )
        ring_dir, ring_cfg, ring_msgs, _ = _simulate(
            args.ring_scenario, args.travel, args.seed, Path(tmp)
        )
        scans = [m.record for m in lidar_msgs if isinstance(m.record, LidarScan)]
        frames = [m.record for m in ring_msgs if isinstance(m.record, RingFrame)]
        stage(
            "read LiDAR scan (per msg)",
            lambda: (_read_ms(lidar_dir, lidar_cfg, Role.LIDAR, args.repeats), len(scans)),
        )
        stage(
            "read ring frame (per msg)",
            lambda: (_read_ms(ring_dir, ring_cfg, Role.RING, args.repeats), len(frames)),
        )
        stage(
            "LiDAR preprocess (per scan)",
            lambda: (_ms_each(lambda s: preprocess_scan(s, lidar_cfg), scans), len(scans)),
        )

        frontend = LidarFrontend(lidar_cfg)
        keyframes = [
            kf for s in scans if (kf := frontend.add_scan(s, lidar_sim.truth_pose)) is not None
        ]
        if len(keyframes) < 2:
            raise SystemExit(
                f"--travel {args.travel}: only {len(keyframes)} LiDAR keyframe(s); drive farther"
            )
        target, source = keyframes[len(keyframes) // 2 - 1], keyframes[len(keyframes) // 2]
        fc = lidar_cfg.frontend.lidar
        T_init = invert(target.T_odom_base) @ source.T_odom_base

        def registration() -> None:
            register(
                source.points_base[source.wall_mask],
                target.points_base[target.wall_mask],
                T_init,
                max_correspondence_m=fc.max_correspondence_m,
                robust_kernel_m=fc.robust_kernel_m,
                max_iterations=fc.max_iterations,
                normal_radius_m=fc.normal_radius_m,
            )

        n_src, n_tgt = int(source.wall_mask.sum()), int(target.wall_mask.sum())
        stage(
            f"registration ({n_src} on {n_tgt} pts)",
            lambda: (_ms(registration, args.repeats), args.repeats),
        )
        n_graph = 5 * args.repeats
        stage(
            "graph update (OnlineSmoother, 1 kf)",
            lambda: (_smoother_ms(ring_cfg, n_graph, args.seed), n_graph),
        )
        stage(
            "PipeSlam keyframe, LiDAR, online",
            lambda: _slam_keyframe_ms(lidar_msgs, lidar_cfg, "lidar"),
        )
        stage(
            "PipeSlam keyframe, ring, online",
            lambda: _slam_keyframe_ms(ring_msgs, ring_cfg, "ring"),
        )
        points = _cylinder_points(5000, args.seed)
        stage(
            "cylinder fit (5k points)",
            lambda: (_ms(lambda: fit_cylinder(points, seed=args.seed), args.repeats), args.repeats),
        )
        ring = RingFrontend(ring_cfg)
        stage(
            "ring frame process (per frame)", lambda: (_ms_each(ring.process, frames), len(frames))
        )
    return {
        "machine": {
            "nproc": os.cpu_count(),
            "python": platform.python_version(),
            "numpy": np.__version__,
            "platform": platform.platform(),
            "loadavg_before": load_before,
            "loadavg_after": os.getloadavg(),
        },
        "seed": args.seed,
        "travel_m": args.travel,
        "repeats": args.repeats,
        "scenarios": {"lidar": args.lidar_scenario, "ring": args.ring_scenario},
        "baseline": "np.sort of 2e6 float64 + 400x400 matmul, median of --repeats, timed before each stage",
        "stages": rows,
    }


def format_table(rows: list[dict[str, Any]]) -> str:
    """The stages as a Markdown table: wall and CPU ms, their baselines and ratios."""
    lines = [
        "| stage | wall ms | baseline wall ms | wall ratio | CPU ms | baseline CPU ms | CPU ratio | samples |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        cells = [
            "n/a" if r[key] is None or r[key] != r[key] else f"{r[key]:{spec}}"  # not measured
            for key, spec in (
                ("wall_ms", ".2f"),
                ("baseline_wall_ms", ".1f"),
                ("wall_ratio", ".3g"),
                ("cpu_ms", ".2f"),
                ("baseline_cpu_ms", ".1f"),
                ("cpu_ratio", ".3g"),
            )
        ]
        lines.append(f"| {r['stage']} | " + " | ".join(cells) + f" | {r['samples']} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--repeats", type=int, default=7, help="timed calls per stage (after one warm-up)"
    )
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument(
        "--travel", type=float, default=0.6, help="metres driven in each simulated mission"
    )
    parser.add_argument("--lidar-scenario", default="demo")
    parser.add_argument("--ring-scenario", default="pirate")
    parser.add_argument(
        "--json", type=Path, default=None, help="also write the result as JSON here"
    )
    args = parser.parse_args()
    result = run_benchmark(args)
    machine = result["machine"]
    print(f"baseline: {result['baseline']}")
    print(
        f"nproc {machine['nproc']}, python {machine['python']}, load average before "
        f"{machine['loadavg_before'][0]:.2f}, after {machine['loadavg_after'][0]:.2f}"
    )
    print(format_table(result["stages"]))
    if args.json is not None:
        write_json(args.json, result)


if __name__ == "__main__":
    main()
