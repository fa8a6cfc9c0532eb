"""CPU cost of the laser-ring path, stage by stage, on one ring mission, with ratios to a fixed unit.

Run: ``.venv/bin/python benchmarks/ring_stages.py MISSION [--mode batch|online] [--repeat 3]
[--frames-per-batch 12] [--json OUT]``.

Every figure is this thread's CPU time (``time.thread_time``), the minimum
over ``--repeat`` runs (each stage's own minimum), so other jobs on a shared
machine inflate it less than wall time.  Each is also given in **units**: the CPU time of a fixed
in-process workload (:func:`baseline_unit`, numpy on ring-sized arrays and a
Python loop) measured in the same run, so two runs on machines of different
speed or load compare by their unit ratios.

* ``reading``: every IMU, encoder and ring message of the mission, decoded;
* ``front end per frame``: :meth:`RingFrontend.process` frame by frame and
  :meth:`RingFrontend.process_batch` in stacks of ``--frames-per-batch``;
* ``estimate``: :func:`pipeslam.pipeline.estimate`, and inside it the
  stages of :class:`~pipeslam.estimation.slam.PipeSlam` (front end batches,
  the rest of keyframe building, axis fits, dead-reckoning queries, graph
  updates ``smoother.add``, the final solve ``smoother.finish``), each the
  CPU spent in that call minus the stages nested in it; ``other`` is the
  remainder (reading, message handling, factor building).  The stages are
  timed by wrapping those functions for the run (the wrapper costs about
  1 µs per call); the real-time factor is the mission's duration over the
  estimate's CPU time and over its wall time.
"""

from __future__ import annotations

import argparse
import json
import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

import pipeslam.estimation.axis_factors as axis_factors
import pipeslam.estimation.slam as slam
import pipeslam.estimation.smoother as smoother
from pipeslam.estimation.deadreckoning import DeadReckoning
from pipeslam.frontend.ring import RingFrontend
from pipeslam.io import open_mission, resolve_mission_path
from pipeslam.io.atomic import write_text
from pipeslam.pipeline import estimate, resolve_config
from pipeslam.types import RingFrame, Role

# (owner, attribute, stage): the calls whose CPU is attributed to a stage
STAGES: tuple[tuple[Any, str, str], ...] = (
    (RingFrontend, "process_batch", "front end (batches)"),
    (slam, "build_ring_keyframe", "keyframe building (rest)"),
    (slam, "start_fit", "axis fits"),
    (axis_factors, "fit_cylinder", "axis fits"),
    (DeadReckoning, "poses_at", "dead-reckoning queries"),
    (DeadReckoning, "distance_at", "dead-reckoning queries"),
    (smoother.OnlineSmoother, "add", "graph updates"),
    (smoother.BatchSmoother, "add", "graph updates"),
    (smoother.BatchSmoother, "finish", "final solve"),
    (smoother.OnlineSmoother, "finish", "final solve"),
)


def baseline_unit(repeat: int = 5) -> float:
    """CPU seconds (minimum of ``repeat``) of a fixed workload shaped like the ring path's work.

    200 rounds of: elementwise numpy on a (12, 360) array, a batched (12, 5, 360) × (12, 360, 5)
    product, a (12, 5, 5) solve, and a 300-step Python loop.
    """
    rng = np.random.default_rng(0)
    a = rng.random((12, 360))
    J = rng.random((12, 5, 360))
    H = np.eye(5) * 10.0 + rng.random((12, 5, 5))
    g = rng.random((12, 5, 1))
    best = np.inf
    for _ in range(repeat):
        t0 = time.thread_time()
        for _ in range(200):
            b = np.sqrt(a * a + 1.0) - a
            np.matmul(J * b[:, None, :], J.transpose(0, 2, 1))
            np.linalg.solve(H, g)
            total = 0
            for i in range(300):
                total += i
        best = min(best, time.thread_time() - t0)
    return best


@contextmanager
def stage_timers(acc: dict[str, float]) -> Iterator[None]:
    """Attribute CPU to :data:`STAGES` while active (exclusive of nested stages)."""
    stack: list[float] = []
    saved: list[tuple[Any, str, Callable[..., Any]]] = []

    def wrap(fn: Callable[..., Any], label: str) -> Callable[..., Any]:
        def timed(*args: Any, **kwargs: Any) -> Any:
            t0 = time.thread_time()
            stack.append(0.0)
            try:
                return fn(*args, **kwargs)
            finally:
                dt = time.thread_time() - t0
                acc[label] += dt - stack.pop()
                if stack:
                    stack[-1] += dt

        return timed

    for owner, name, label in STAGES:
        fn = owner.__dict__[name] if isinstance(owner, type) else getattr(owner, name)
        saved.append((owner, name, fn))
        setattr(owner, name, wrap(fn, label))
    try:
        yield
    finally:
        for owner, name, fn in reversed(saved):
            setattr(owner, name, fn)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mission", type=Path)
    parser.add_argument("--mode", default="batch", choices=("batch", "online"))
    parser.add_argument("--frames-per-batch", type=int, default=12)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--json", type=Path, help="also write the figures here")
    parser.add_argument("--set", action="append", default=[], help="config override key=value")
    args = parser.parse_args()
    config = resolve_config(args.mission, overrides=args.set)
    path = resolve_mission_path(args.mission)
    unit = baseline_unit()

    def read() -> list[Any]:
        with open_mission(path, config) as mission:
            return list(mission.messages({Role.IMU, Role.ENCODER, Role.RING}))

    read_s, messages = np.inf, []
    for _ in range(args.repeat):
        t0 = time.thread_time()
        messages = read()
        read_s = min(read_s, time.thread_time() - t0)
    frames = [m.record for m in messages if isinstance(m.record, RingFrame)]
    if not frames:
        raise SystemExit(f"{args.mission}: no ring frames")
    t0 = time.thread_time()
    per_frame = RingFrontend(config)
    for frame in frames[: min(len(frames), 300)]:
        per_frame.process(frame)
    single_s = (time.thread_time() - t0) / min(len(frames), 300)
    batch_s = np.inf
    for _ in range(args.repeat):
        t0 = time.thread_time()
        batched = RingFrontend(config)
        for i in range(0, len(frames), args.frames_per_batch):
            batched.process_batch(frames[i : i + args.frames_per_batch])
        batch_s = min(batch_s, (time.thread_time() - t0) / len(frames))
    runs = []
    for _ in range(args.repeat):
        acc: dict[str, float] = defaultdict(float)
        with stage_timers(acc):
            t0 = time.thread_time()
            products = estimate(args.mission, config, mode=args.mode)
            total = time.thread_time() - t0
        acc["other"] = total - sum(acc.values())
        runs.append((total, products.runtime_s, dict(acc), len(products.trajectory.t_ns)))
    # each stage's and the total's minimum over the repeats (on a loaded machine the
    # minimum is the least disturbed figure; the stage minima need not add up to the total's)
    total, wall, _, n_kf = min(runs, key=lambda r: r[0])
    stages = {name: min(r[2].get(name, 0.0) for r in runs) for name in runs[0][2]}
    truth = args.mission / "truth.json"
    span_s = (frames[-1].t_ns - frames[0].t_ns) * 1e-9
    duration_s = float(json.loads(truth.read_text())["duration_s"]) if truth.exists() else span_s
    unit2 = baseline_unit()
    unit = min(unit, unit2)

    def row(name: str, seconds: float, per: str = "") -> str:
        digits = 3 if per else 1
        return f"{name:28s} {seconds * 1e3:9.{digits}f} ms  {seconds / unit:8.3f} units{per}"

    print(
        f"mission {args.mission}: {duration_s:.1f} s, {len(messages)} messages, {len(frames)} ring "
        f"frames, {n_kf} keyframes; mode {args.mode}; unit {unit * 1e3:.1f} ms CPU"
    )
    print(row("reading", read_s))
    print(row("front end, frame by frame", single_s, " per frame"))
    print(row(f"front end, stacks of {args.frames_per_batch}", batch_s, " per frame"))
    print(f"estimate ({args.mode}), CPU by stage:")
    for name, seconds in sorted(stages.items(), key=lambda kv: -kv[1]):
        print(row("  " + name, seconds))
    print(row("  total", total))
    print(
        f"real-time factor {duration_s / total:.1f} (CPU), {duration_s / wall:.1f} (wall {wall:.2f} s)"
    )
    if args.json:
        out = {
            "mission": str(args.mission),
            "mode": args.mode,
            "duration_s": duration_s,
            "unit_s": unit,
            "reading_s": read_s,
            "frontend_frame_s": single_s,
            "frontend_batch_frame_s": batch_s,
            "estimate_cpu_s": total,
            "estimate_wall_s": wall,
            "stages_s": stages,
            "keyframes": n_kf,
        }
        write_text(args.json, json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
