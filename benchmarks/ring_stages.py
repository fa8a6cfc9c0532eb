"""CPU cost of the laser-ring path, stage by stage, on one ring mission.

Run: ``.venv/bin/python benchmarks/ring_stages.py MISSION [--mode batch|online] [--frames-per-batch 12]``.

Measured with ``time.process_time`` (CPU seconds of this process, so other
jobs on a shared machine inflate it less than wall time):

* reading: every IMU, encoder and ring message of the mission;
* ring front end per frame: :meth:`RingFrontend.process` frame by frame, and
  :meth:`RingFrontend.process_batch` over stacks of ``--frames-per-batch``
  frames (about one keyframe's worth), with the ratio;
* the whole estimate (:func:`pipeslam.pipeline.estimate`): CPU, wall, the
  real-time factor (mission duration / wall and / CPU), and the per-keyframe
  update time ``RunProducts.keyframe_update_s`` (median, 99th percentile).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from pipeslam.frontend.ring import RingFrontend
from pipeslam.io import open_mission, resolve_mission_path
from pipeslam.pipeline import estimate, resolve_config
from pipeslam.types import RingFrame, Role


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mission", type=Path)
    parser.add_argument("--mode", default="batch", choices=("batch", "online"))
    parser.add_argument("--frames-per-batch", type=int, default=12)
    args = parser.parse_args()
    config = resolve_config(args.mission)
    path = resolve_mission_path(args.mission)
    t0 = time.process_time()
    with open_mission(path, config) as mission:
        messages = list(mission.messages({Role.IMU, Role.ENCODER, Role.RING}))
    read_s = time.process_time() - t0
    frames = [m.record for m in messages if isinstance(m.record, RingFrame)]
    if not frames:
        raise SystemExit(f"{args.mission}: no ring frames")
    t0 = time.process_time()
    per_frame = RingFrontend(config)
    for frame in frames:
        per_frame.process(frame)
    single_s = time.process_time() - t0
    t0 = time.process_time()
    batched = RingFrontend(config)
    for i in range(0, len(frames), args.frames_per_batch):
        batched.process_batch(frames[i : i + args.frames_per_batch])
    batch_s = time.process_time() - t0
    t0 = time.process_time()
    products = estimate(args.mission, config, mode=args.mode)
    cpu_s = time.process_time() - t0
    span_s = (frames[-1].t_ns - frames[0].t_ns) * 1e-9
    truth = args.mission / "truth.json"
    duration_s = float(json.loads(truth.read_text())["duration_s"]) if truth.exists() else span_s
    update_ms = 1e3 * np.asarray(products.keyframe_update_s)
    print(
        f"mission {args.mission} ({duration_s:.1f} s, {len(messages)} messages, {len(frames)} ring frames)"
    )
    print(f"reading                 {read_s:.2f} s CPU")
    print(
        f"front end per frame     {1e3 * single_s / len(frames):.3f} ms frame by frame, "
        f"{1e3 * batch_s / len(frames):.3f} ms in stacks of {args.frames_per_batch} "
        f"({single_s / batch_s:.1f}x)"
    )
    print(
        f"estimate ({args.mode})       {cpu_s:.2f} s CPU, {products.runtime_s:.2f} s wall: real-time factor "
        f"{duration_s / products.runtime_s:.1f} (wall), {duration_s / cpu_s:.1f} (CPU)"
    )
    print(
        f"keyframes               {len(update_ms)}: update median {np.median(update_ms):.1f} ms, "
        f"p99 {np.percentile(update_ms, 99):.1f} ms (wall)"
    )


if __name__ == "__main__":
    main()
