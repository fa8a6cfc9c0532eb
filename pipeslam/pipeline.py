"""One run: mission in, outputs out.

``run_mission`` resolves the recording, streams its messages in time order
into the chosen method's estimator, and hands the resulting
:class:`~pipeslam.products.RunProducts` to the analysis and report stages.
Every method (pipeslam's graph and the baselines) goes through the same
path, so ``eval`` and ``bench`` treat them alike.
"""

from __future__ import annotations

import logging
import re
import time
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Literal

import numpy as np

from pipeslam.analysis.windows import analyze_mission
from pipeslam.baselines import level_first_pose, run_kiss_icp, run_two_step
from pipeslam.config import PipeslamConfig, config_to_yaml, load_config
from pipeslam.errors import EstimationError, InputError
from pipeslam.estimation.deadreckoning import DeadReckoning
from pipeslam.estimation.odometry_map import dead_reckoned_map
from pipeslam.estimation.slam import PipeSlam
from pipeslam.io import Mission, find_mission_config, open_mission, resolve_mission_path
from pipeslam.io.atomic import write_text
from pipeslam.memory import release_free_memory
from pipeslam.outputs import write_trajectory_outputs
from pipeslam.products import RunProducts
from pipeslam.progress import track
from pipeslam.report import write_run_outputs
from pipeslam.report.outputs import write_unanalysed_outputs
from pipeslam.types import EncoderSample, ImuSample, LidarScan, Message, RingFrame, Role

__all__ = ["METHODS", "estimate", "resolve_config", "run_mission"]

log = logging.getLogger(__name__)

Method = Literal["pipeslam", "odometry", "kiss-icp", "two-step"]
METHODS: tuple[str, ...] = ("pipeslam", "odometry", "kiss-icp", "two-step")


def resolve_config(
    mission: Path, files: Iterable[Path] = (), overrides: Iterable[str] = ()
) -> PipeslamConfig:
    """The run's configuration: defaults < the mission's own mission.yaml < files < overrides."""
    base = find_mission_config(Path(mission)) or {}
    return load_config(files, overrides, base=base)


def _sensor_of(mission: Mission) -> str:
    """``"lidar"``, ``"ring"`` or ``"none"``: the exteroceptive stream the mission carries."""
    roles = {s.role for s in mission.streams if s.count > 0}
    return "lidar" if Role.LIDAR in roles else "ring" if Role.RING in roles else "none"


def _messages_with_progress(
    mission: Mission, roles: set[Role], what: str = "reading mission"
) -> Iterator[Message]:
    total = sum(s.count for s in mission.streams if s.role in roles)
    if total == 0:
        found = ", ".join(f"{s.topic} ({s.msgtype})" for s in mission.streams) or "no streams"
        raise InputError(f"{mission.path}: no usable stream for this method (found {found})")
    yield from track(mission.messages(roles), what, total=total)


def _dead_reckoning(mission: Mission, config: PipeslamConfig) -> DeadReckoning:
    """One pass over the IMU and encoder streams."""
    dead_reckoning = DeadReckoning(config.imu.extrinsic.T_base_sensor)
    for msg in _messages_with_progress(mission, {Role.IMU, Role.ENCODER}, "dead reckoning"):
        if isinstance(msg.record, ImuSample):
            dead_reckoning.add_imu(msg.record)
        elif isinstance(msg.record, EncoderSample):
            dead_reckoning.add_encoder(msg.record)
    dead_reckoning.finish_imu()
    return dead_reckoning


def _sensor_records(mission: Mission, sensor: str) -> Iterator[LidarScan | RingFrame]:
    role = Role.LIDAR if sensor == "lidar" else Role.RING
    for msg in _messages_with_progress(mission, {role}, f"{sensor} frames"):
        yield msg.record  # type: ignore[misc]


def _estimate_baseline(
    method: str, mission: Mission, config: PipeslamConfig, sensor: str
) -> RunProducts:
    """``odometry`` (dead reckoning, with its map), ``kiss-icp`` or ``two-step``."""
    dead_reckoning = _dead_reckoning(mission, config)
    if method == "odometry":
        trajectory = dead_reckoning.trajectory()
        points, index = np.zeros((0, 3)), np.zeros(0, dtype=np.int64)
        if sensor != "none":
            records = _sensor_records(mission, sensor)
            points, index = dead_reckoned_map(records, dead_reckoning, config, trajectory.t_ns)
        notes = (
            []
            if dead_reckoning.has_imu
            else ["no IMU stream: the path is a straight line along the first heading"]
        )
        return RunProducts(
            method="odometry",
            mode="batch",
            sensor=sensor,  # type: ignore[arg-type]
            trajectory=trajectory,
            points_map=points,
            point_pose_index=index,
            notes=notes,
        )
    if sensor == "none":
        raise EstimationError(
            f"--method {method} needs a LiDAR or laser-ring stream; {mission.path} has none"
        )
    records = _sensor_records(mission, sensor)  # ring frames are stacked into scans
    if method == "kiss-icp":
        first = dead_reckoning.poses_at(np.array([dead_reckoning.trajectory().t_ns[0]]))[0]
        return run_kiss_icp(
            records, config, T_map_base0=level_first_pose(first), poses_at=dead_reckoning.poses_at
        )
    return run_two_step(records, dead_reckoning.poses_at, config)


def _estimate_graph(
    messages: Iterable[Message],
    config: PipeslamConfig,
    mode: str,
    sensor: str,
    realtime: bool = False,
) -> RunProducts:
    """Feed the graph estimator; with ``realtime``, at the sensors' own pace.

    In real-time replay a message is handed over no earlier than its stamp
    (relative to the first) on the wall clock, as it would arrive on the
    robot; each keyframe's latency is the wall time from the arrival of the
    message that closed it to its pose estimate.  Each keyframe's CPU time
    (``RunProducts.keyframe_cpu_s``) is this thread's CPU time over the
    messages read and fed since the previous keyframe closed.
    """
    slam = PipeSlam(config, mode, sensor)
    latencies: list[float] = []
    cpu: list[float] = []
    cpu_mark = time.thread_time()
    t0_msg: int | None = None
    t0_wall = time.perf_counter()
    for msg in messages:
        if realtime:
            if t0_msg is None:
                t0_msg, t0_wall = msg.t_ns, time.perf_counter()
            due = t0_wall + (msg.t_ns - t0_msg) * 1e-9
            wait = due - time.perf_counter()
            if wait > 0:
                time.sleep(wait)
            closed = slam.feed(msg) is not None
            if closed:  # latency counts any backlog: the message arrived at `due`
                latencies.append(time.perf_counter() - due)
        else:
            closed = slam.feed(msg) is not None
        if closed:
            now = time.thread_time()
            cpu.append(now - cpu_mark)
            cpu_mark = now
    products = slam.finish()
    products.keyframe_cpu_s = np.asarray(cpu)
    if realtime and latencies:
        lat = np.asarray(latencies)
        kept_up = bool(np.percentile(lat, 99) < 0.1 and lat[-min(len(lat), 20) :].mean() < 0.5)
        products.notes.append(
            f"real-time replay: keyframe latency median {np.median(lat) * 1e3:.1f} ms, "
            f"p99 {np.percentile(lat, 99) * 1e3:.1f} ms, max {lat.max() * 1e3:.1f} ms; "
            f"{'kept up' if kept_up else 'fell behind'} with the sensors"
        )
        products.keyframe_update_s = lat
    return products


def estimate(
    mission: Path,
    config: PipeslamConfig,
    *,
    method: Method = "pipeslam",
    mode: Literal["batch", "online"] = "batch",
    realtime: bool = False,
) -> RunProducts:
    """Run one method over a mission and return what it estimated.

    ``realtime`` replays the mission at sensor rate (``--mode online --realtime``).
    """
    if method not in METHODS:
        raise EstimationError(f"--method {method}: expected one of {', '.join(METHODS)}")
    start = time.perf_counter()
    with open_mission(resolve_mission_path(Path(mission)), config) as opened:  # opened once
        sensor = _sensor_of(opened)
        if method == "pipeslam" and sensor != "none":
            roles = {Role.IMU, Role.ENCODER, Role.LIDAR if sensor == "lidar" else Role.RING}
            products = _estimate_graph(
                _messages_with_progress(opened, roles), config, mode, sensor, realtime
            )
        elif method == "pipeslam":
            products = _estimate_baseline("odometry", opened, config, sensor)
            products.method = "pipeslam"
            products.notes.append(
                "no LiDAR or ring stream: the estimate is encoder + IMU dead reckoning"
            )
        else:
            products = _estimate_baseline(method, opened, config, sensor)
    products.mode = mode
    products.runtime_s = time.perf_counter() - start
    return products


def _rounded(text: str) -> str:
    """``text`` with every decimal of more than 4 places written to 4 significant digits."""
    return re.sub(r"\d+\.\d{5,}", lambda m: f"{float(m.group()):.4g}", text)


def run_mission(
    mission: Path,
    config: PipeslamConfig,
    out_dir: Path,
    *,
    method: Method = "pipeslam",
    mode: Literal["batch", "online"] = "batch",
    realtime: bool = False,
    on_stage: Callable[[str, RunProducts], None] | None = None,
) -> RunProducts:
    """Estimate, analyse and write every output of one run into ``out_dir``.

    A long map is analysed in overlapping windows along the pipe
    (:func:`~pipeslam.analysis.windows.analyze_mission`), so the analysis's
    memory stays bounded whatever the mission's length.  Per-point arrays
    that no later stage reads are released as soon as they are done with
    (``point_sigma_m`` before the analysis, ``point_pose_index`` after it):
    the returned products do not hold them.

    Raises :class:`EstimationError` (after writing the trajectory,
    covariance, keyframes and map.ply with unknown deviations, and a
    report.json naming the failure) when the map cannot be analysed, e.g. a
    baseline whose trajectory collapsed.  ``on_stage(name, products)``, if
    given, is called as each stage ends: ``"estimate"``, ``"analysis"``,
    ``"outputs"`` (for benchmarks measuring time and memory per stage).
    """
    done = on_stage or (lambda _name, _products: None)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_text(
        out_dir / "config.yaml",
        f"# resolved config of the run on {mission}\n" + config_to_yaml(config),
    )
    products = estimate(mission, config, method=method, mode=mode, realtime=realtime)
    done("estimate", products)
    if not len(products.points_map):
        write_trajectory_outputs(out_dir, products)
        done("outputs", products)
        return products
    products.point_sigma_m = None  # read by no analysis stage and in no output file
    try:
        analysis = analyze_mission(products, config)
    except (EstimationError, InputError) as err:
        reason = _rounded(str(err).splitlines()[0] if str(err) else type(err).__name__)
        write_unanalysed_outputs(out_dir, products, config, reason)
        raise EstimationError(
            f"{out_dir}: the {products.method} map of {len(products.points_map)} points could not be "
            f"analysed ({reason}); trajectory.tum, covariance.npz and map.ply are written"
        ) from err
    products.point_pose_index = None  # the analysis was its last reader
    release_free_memory()  # the analysis windows' freed heap, before the output files
    done("analysis", products)
    write_run_outputs(out_dir, products, analysis, config)
    done("outputs", products)
    return products
