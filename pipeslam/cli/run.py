"""`pipeslam run MISSION`: estimate trajectory, map, diameters and anomalies."""

from __future__ import annotations

from pathlib import Path

import typer

from pipeslam.cli.options import CONFIG_OPTION, SET_OPTION
from pipeslam.errors import ConfigError
from pipeslam.pipeline import METHODS, resolve_config, run_mission


def command(
    mission: Path = typer.Argument(..., help="ROS 1 .bag, ROS 2 folder/.db3/.mcap, log folder, or a `pipeslam simulate` folder."),
    out: Path = typer.Option(Path("pipeslam-run"), "--out", "-o", help="Output folder."),
    mode: str = typer.Option("batch", "--mode", help="batch (smooth the whole mission) or online (iSAM2, keyframe by keyframe)."),
    method: str = typer.Option("pipeslam", "--method", help=f"One of: {', '.join(METHODS)}."),
    realtime: bool = typer.Option(False, "--realtime", help="online only: replay at sensor rate and report latency."),
    config: list[Path] = CONFIG_OPTION,
    set_: list[str] = SET_OPTION,
) -> None:
    """Estimate the trajectory, map, diameters and anomalies of one mission."""
    if mode not in ("batch", "online"):
        raise ConfigError(f"--mode {mode!r}: expected batch or online")
    if method not in METHODS:
        raise ConfigError(f"--method {method!r}: expected one of {', '.join(METHODS)}")
    if realtime and mode != "online":
        raise ConfigError("--realtime replays the mission for --mode online only")
    cfg = resolve_config(mission, config or [], set_ or [])
    products = run_mission(mission, cfg, out, method=method, mode=mode, realtime=realtime)  # type: ignore[arg-type]
    typer.echo(
        f"{products.method} ({products.mode}): {len(products.trajectory)} poses, "
        f"{products.trajectory.distance_m:.3f} m in {products.runtime_s:.1f} s → {out}"
    )
    for note in products.notes:
        typer.echo(f"  {note}")
