"""Milliseconds and points per keyframe of the LiDAR front end, stage by stage.

Run: ``.venv/bin/python benchmarks/frontend_lidar.py [--scenario lab] [--scans 60] [--seed 1]
[--set frontend.lidar.key=value ...]``.
Simulates the first ``--scans`` LiDAR frames of a scenario (fixed seed), runs
:class:`pipeslam.frontend.lidar.LidarFrontend` on them with the true motion,
over-counting travel by ``--overcount``, as the prediction, and prints, per keyframe on average: frames, raw points,
kept points, wall points, the time of the per-scan work (preprocess + deskew)
and of the keyframe work (local fit, registration); the registration errors
against the true relative poses in units of the claimed σ (and the NEES);
and the statistical outlier removal of open3d against the cKDTree version.

Machine load varies (the machine is shared), so the CPU time is also given
in units of a fixed baseline workload timed in the same process (a KD-tree
built on 20 000 seeded random points and queried for their 16 nearest
neighbours, timed before and after the run): compare ``total / baseline``
between versions, not raw ms.  The prediction's own cost (the simulator's
pose lookup, standing in for the caller's dead reckoning) is timed apart and
left out of the total.
The front end's budget (issue 7) is CPU ms per second of data.
"""

from __future__ import annotations

import argparse
import itertools
import time
from collections import defaultdict
from collections.abc import Callable
from typing import Any

import numpy as np
import open3d as o3d

import pipeslam.frontend.lidar as lidar_stage
import pipeslam.frontend.local_fit as local_fit
from pipeslam.config import load_config
from pipeslam.frontend.keyframes import KeyframeAggregator
from pipeslam.frontend.lidar import LidarFrontend
from pipeslam.frontend.lidar_preprocess import statistical_outlier_mask
from pipeslam.frontend.local_map import LocalMap
from pipeslam.sim import load_scenario, simulate_mission
from pipeslam.sim.replay import errors_in_claimed_sigmas, registration_errors
from pipeslam.types import LidarScan, Role


def _timed(store: dict[str, np.ndarray], name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        start = np.array([time.perf_counter(), time.process_time()])
        try:
            return fn(*args, **kwargs)
        finally:
            store[name] += np.array([time.perf_counter(), time.process_time()]) - start

    return wrapper


def _baseline_cpu_s(repeats: int = 5) -> float:
    """Median CPU seconds of the fixed reference workload (see the module docstring)."""
    from scipy.spatial import cKDTree

    points = np.random.default_rng(0).uniform(-1.0, 1.0, (20_000, 3))
    times = []
    for _ in range(repeats):
        start = time.process_time()
        cKDTree(points).query(points, k=17)
        times.append(time.process_time() - start)
    return float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="lab")
    parser.add_argument("--scans", type=int, default=60)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument(
        "--overcount", type=float, default=0.02, help="relative travel error of the prediction"
    )
    parser.add_argument(
        "--set", action="append", default=[], help="config override section.key=value (repeatable)"
    )
    args = parser.parse_args()

    sim = simulate_mission(load_scenario(args.scenario), seed=args.seed)
    records = (m.record for m in sim.messages() if m.role == Role.LIDAR)
    scans = [r for r in itertools.islice(records, args.scans) if isinstance(r, LidarScan)]
    config = load_config(overrides=args.set, base=sim.mission_config)

    spent: dict[str, np.ndarray] = defaultdict(lambda: np.zeros(2))
    stages = (
        "preprocess_scan",
        "deskew_to_odom",
        "voxel_reduce",
        "isolated_outlier_mask",
        "fit_local_pipe",
        "register",
    )
    for name in stages:
        if hasattr(lidar_stage, name):  # older versions lack some stages
            setattr(lidar_stage, name, _timed(spent, name, getattr(lidar_stage, name)))
    methods = (  # the rest of the keyframe work
        (KeyframeAggregator, "close", "aggregate (close)"),
        (LidarFrontend, "_map_normals", "map normals"),
        (LidarFrontend, "_thin", "thin the wall"),
        (LocalMap, "add_keyframe", "local map update"),
    )
    for owner, name, label in methods:
        if hasattr(owner, name):
            setattr(owner, name, _timed(spent, label, getattr(owner, name)))
    if hasattr(local_fit, "_second_fit"):  # part of fit_local_pipe
        local_fit._second_fit = _timed(spent, "  (bend test in it)", local_fit._second_fit)

    def truth_overcounted(t_ns: np.ndarray) -> np.ndarray:  # dead reckoning over-counting travel
        T = sim.truth_pose(t_ns)
        T[:, :3, 3] *= 1.0 + args.overcount
        return T

    # the simulator's pose lookup is slow and is the caller's cost, not the front end's
    predicted = _timed(spent, "prediction (excluded)", truth_overcounted)

    base_before = _baseline_cpu_s()
    frontend = LidarFrontend(config)
    start = np.array([time.perf_counter(), time.process_time()])
    keyframes = [kf for s in scans if (kf := frontend.add_scan(s, predicted)) is not None]
    total = np.array([time.perf_counter(), time.process_time()]) - start
    n = max(len(keyframes), 1)

    print(f"{args.scenario} seed {args.seed}: {len(scans)} scans -> {len(keyframes)} keyframes")
    print(f"  frames/keyframe        {np.mean([k.n_frames for k in keyframes]):8.1f}")
    print(f"  raw points/keyframe    {sum(len(s.points) for s in scans) / n:8.0f}")
    print(f"  kept points/keyframe   {np.mean([len(k.points_base) for k in keyframes]):8.0f}")
    print(f"  wall points/keyframe   {np.mean([k.wall_mask.sum() for k in keyframes]):8.0f}")
    base = 0.5 * (base_before + _baseline_cpu_s())  # the load may change during the run
    data_s = (scans[-1].t_ns - scans[0].t_ns) * 1e-9 + 0.1
    total = total - spent["prediction (excluded)"]
    print("  ms per keyframe            wall      cpu (all threads)")
    for name, seconds in [*spent.items(), ("total (excl. prediction)", total)]:
        print(f"  {name:<24} {1e3 * seconds[0] / n:8.1f} {1e3 * seconds[1] / n:8.1f}")
    print(f"  CPU ms per second of data  {1e3 * total[1] / data_s:8.1f}  ({data_s:.1f} s of data)")
    print(f"  baseline workload cpu ms   {1e3 * base:8.1f}")
    print(
        f"  total cpu / baseline       {total[1] / base:8.2f}  per second of data: {total[1] / data_s / base:.2f}"
    )

    # consistency of the registration information against the true relative poses
    errors, informations, _ = registration_errors(keyframes, sim.truth_pose)
    if len(errors):
        rms = np.sqrt(np.mean(errors_in_claimed_sigmas(errors, informations) ** 2, axis=0))
        nees = np.einsum("ki,kij,kj->k", errors, informations, errors)
        print(
            f"  registration error / claimed sigma along the information's eigen-directions, "
            f"weakest to strongest, rms over {len(errors)} pairs: {np.round(rms, 1)}"
        )
        print(f"  NEES mean {np.mean(nees):.1f} (6 if the information were right)")

    ours, theirs = np.zeros(2), np.zeros(2)
    for s in scans[:20]:
        t0 = np.array([time.perf_counter(), time.process_time()])
        statistical_outlier_mask(s.points, 16, 3.0)
        t1 = np.array([time.perf_counter(), time.process_time()])
        o3d.geometry.PointCloud(o3d.utility.Vector3dVector(s.points)).remove_statistical_outlier(
            16, 3.0
        )
        t2 = np.array([time.perf_counter(), time.process_time()])
        ours, theirs = ours + (t1 - t0), theirs + (t2 - t1)
    print(
        f"  outlier removal per scan (wall/cpu ms): cKDTree {1e3 * ours[0] / 20:.1f}/{1e3 * ours[1] / 20:.1f}, "
        f"open3d {1e3 * theirs[0] / 20:.1f}/{1e3 * theirs[1] / 20:.1f}"
    )


if __name__ == "__main__":
    main()
