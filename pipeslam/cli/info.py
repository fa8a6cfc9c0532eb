"""`pipeslam info MISSION`: the streams of a mission and what each will be used as."""

from __future__ import annotations

import sys
from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

from pipeslam.cli.options import CONFIG_OPTION, SET_OPTION
from pipeslam.config import load_config
from pipeslam.io import find_mission_config, open_mission
from pipeslam.types import StreamInfo

_COLUMNS = ("topic", "message type", "count", "rate Hz", "span s", "role", "notes")


def _row(s: StreamInfo, t0: int | None) -> tuple[str, ...]:
    span = "-"
    if s.start_ns is not None and s.end_ns is not None and t0 is not None:
        span = f"{(s.start_ns - t0) * 1e-9:.2f}..{(s.end_ns - t0) * 1e-9:.2f}"
    return (
        s.topic,
        s.msgtype,
        str(s.count),
        f"{s.rate_hz:.2f}",
        span,
        s.role.value,
        "; ".join(s.notes),
    )


def _plain(rows: list[tuple[str, ...]]) -> str:
    table = [_COLUMNS, *rows]
    widths = [max(len(r[i]) for r in table) for i in range(len(_COLUMNS) - 1)]
    lines = [
        "  ".join(c.ljust(w) for c, w in zip(r[:-1], widths, strict=True)) + "  " + r[-1]
        for r in table
    ]
    return "\n".join(line.rstrip() for line in lines)


_MISSION_ARG = typer.Argument(
    ..., help="ROS 1 .bag, ROS 2 folder/.db3/.mcap, log folder, or a `pipeslam simulate` folder."
)


def command(
    mission: Path = _MISSION_ARG,
    config: list[Path] = CONFIG_OPTION,
    set_: list[str] = SET_OPTION,
) -> None:
    """List the streams found (topic, message type, count, rate, time span) and the role of each."""
    cfg = load_config(config or [], set_ or [], base=find_mission_config(mission))
    with open_mission(mission, cfg) as m:
        streams = m.streams
        header = f"{m.path} ({m.kind}): {len(streams)} streams"
    starts = [s.start_ns for s in streams if s.start_ns is not None]
    t0 = min(starts) if starts else None
    ends = [s.end_ns for s in streams if s.end_ns is not None]
    if t0 is not None and ends:
        header += f", {(max(ends) - t0) * 1e-9:.2f} s (span from the first message)"
    rows = [_row(s, t0) for s in streams]
    if sys.stdout.isatty():
        table = Table(title=header, title_justify="left")
        for name in _COLUMNS:
            table.add_column(name, overflow="fold")
        for row in rows:
            table.add_row(*row)
        Console().print(table)
    else:
        typer.echo(header)
        typer.echo(_plain(rows))
