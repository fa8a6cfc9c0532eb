"""`pipeslam run MISSION`: estimate trajectory, map, diameters and anomalies."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from pipeslam.cli.options import ConfigFiles, Overrides
from pipeslam.errors import ConfigError
from pipeslam.pipeline import METHODS, resolve_config, run_mission


def command(
    mission: Annotated[
        Path, typer.Argument(help="ROS 1 .bag, ROS 2 folder/.db3/.mcap, log folder, or a `pipeslam simulate` folder.")
    ],
    out: Annotated[Path, typer.Option("--out", "-o", help="Output folder.")] = Path("pipeslam-run"),
    mode: Annotated[
        str, typer.Option("--mode", help="batch (smooth the whole mission) or online (fixed-lag, keyframe by keyframe).")
    ] = "batch",
    method: Annotated[str, typer.Option("--method", help=f"One of: {', '.join(METHODS)}.")] = "pipeslam",
    realtime: Annotated[
        bool, typer.Option("--realtime", help="online only: replay at sensor rate and report latency.")
    ] = False,
    config: ConfigFiles = None,
    set_: Overrides = None,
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
