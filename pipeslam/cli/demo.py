"""`pipeslam demo`: simulate the built-in mission, run the whole pipeline on it, score it."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer

from pipeslam.pipeline import resolve_config, run_mission

DEMO_SCENARIO = "demo"


def command(
    out: Annotated[
        Path, typer.Option("--out", "-o", help="Folder for the mission, the run and the scores.")
    ] = Path("pipeslam-demo"),
    seed: Annotated[int, typer.Option("--seed", help="Seed of the simulated mission.")] = 7,
    mode: Annotated[str, typer.Option("--mode", help="batch or online.")] = "batch",
) -> None:
    """Simulate the built-in mission and run the whole pipeline on it (no input needed)."""
    from pipeslam.cli.evaluate import show_summary
    from pipeslam.evaluation import evaluate_run
    from pipeslam.io.atomic import write_json
    from pipeslam.sim import load_scenario, write_simulation

    start = time.perf_counter()
    mission_dir = out / "mission"
    run_dir = out / "run"
    typer.echo(f"simulating scenario {DEMO_SCENARIO!r} (seed {seed}) → {mission_dir}", err=True)
    write_simulation(load_scenario(DEMO_SCENARIO), mission_dir, seed=seed, fmt="ros1")
    typer.echo(f"running pipeslam ({mode}) → {run_dir}", err=True)
    config = resolve_config(mission_dir)
    run_mission(mission_dir, config, run_dir, mode=mode)  # type: ignore[arg-type]
    scores = evaluate_run(run_dir, mission_dir)
    write_json(run_dir / "eval.json", scores)
    show_summary(scores, f"pipeslam demo: {DEMO_SCENARIO} scenario, seed {seed}")
    typer.echo(f"report: {(run_dir / 'report.html').resolve()}  ({time.perf_counter() - start:.0f} s in all)")
