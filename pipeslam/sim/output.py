"""Write a simulated mission to disk: the recording, mission.yaml, truth.tum and truth.json.

Layout (docs/architecture.md): ``DIR/mission.bag`` (ros1) or ``DIR/mission/``
(ros2 sqlite3, mcap, CSV logs), ``DIR/mission.yaml``, ``DIR/truth.tum``,
``DIR/truth.json``.  Every file is written atomically.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import yaml

from pipeslam.errors import ConfigError
from pipeslam.io import write_mission
from pipeslam.io.atomic import write_json, write_text
from pipeslam.io.tum import write_tum
from pipeslam.progress import track
from pipeslam.sim.mission import simulate_mission
from pipeslam.sim.scenario import Scenario

__all__ = ["FORMATS", "write_simulation"]

FORMATS = ("ros1", "ros2", "mcap", "logs")
MissionFormat = Literal["ros1", "ros2", "mcap", "logs"]


def write_simulation(scenario: Scenario, out_dir: Path | str, seed: int = 1, fmt: str = "ros1") -> Path:
    """Simulate ``scenario`` with noise ``seed`` and write it in ``fmt`` to ``out_dir``; returns ``out_dir``.

    Raises :class:`ConfigError` for an unknown format, or ``logs`` with a LiDAR
    scenario (the log format has no LiDAR stream).
    """
    if fmt not in FORMATS:
        raise ConfigError(f"--format {fmt!r}: expected one of {', '.join(FORMATS)}")
    if fmt == "logs" and scenario.sensor != "ring":
        raise ConfigError(
            f"--format logs: scenario {scenario.name!r} has a LiDAR; the log format holds ring, encoder and IMU only"
        )
    out = Path(out_dir)
    sim = simulate_mission(scenario, seed)
    recording = out / ("mission.bag" if fmt == "ros1" else "mission")
    messages = track(sim.messages(), f"simulating {scenario.name}")
    write_mission(
        recording, fmt, messages,  # type: ignore[arg-type]
        lidar_msgtype=scenario.lidar.msgtype, encoder_msgtype=scenario.encoder.msgtype,
        ticks_per_m=scenario.encoder.ticks_per_m, wheel_radius_m=scenario.encoder.wheel_radius_m,
        ring_invalid_value=scenario.ring.invalid_value,
    )
    header = f"# mission config of simulated scenario {scenario.name!r}, seed {seed}\n"
    write_text(out / "mission.yaml", header + yaml.safe_dump(sim.mission_config, sort_keys=False))
    write_tum(out / "truth.tum", sim.truth_trajectory)
    write_json(out / "truth.json", {**sim.truth, "format": fmt})
    return out
