"""`pipeslam simulate SCENARIO`: write a simulated mission and its ground truth."""

from __future__ import annotations

import logging
import time
from pathlib import Path

import typer

from pipeslam.cli.options import SET_OPTION, overrides

log = logging.getLogger(__name__)

OUT_OPTION = typer.Option(None, "--out", "-o", help="Output folder (default: ./sim-<scenario>-<seed>).")


def command(
    scenario: str = typer.Argument(..., help="A built-in scenario name (lab, pirate, sewer, long, demo, clean) or a YAML file."),
    out: Path = OUT_OPTION,
    seed: int = typer.Option(1, "--seed", help="Seed of the sensor noise (the pipe and the robot's path use the scenario's pipe.seed)."),
    fmt: str = typer.Option("ros1", "--format", "-f", help="ros1 (.bag), ros2 (sqlite3), mcap, or logs (ring missions only)."),
    set_: list[str] = SET_OPTION,
) -> None:
    """Write a mission (bag or log folder), mission.yaml, truth.tum and truth.json."""
    from pipeslam.sim import load_scenario, write_simulation

    spec = load_scenario(scenario, overrides(set_))
    folder = out if out is not None else Path(f"sim-{Path(scenario).stem}-{seed}")
    start = time.perf_counter()
    write_simulation(spec, folder, seed=seed, fmt=fmt)
    log.info("wrote %s (%s, seed %d) in %.1f s", folder, fmt, seed, time.perf_counter() - start)
