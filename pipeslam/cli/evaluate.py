"""`pipeslam eval RUN --truth DIR`: score a run against ground truth, write eval.json, print a table."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from pipeslam.evaluation import evaluate_run, summary_rows
from pipeslam.io.atomic import write_json


def command(
    run: Annotated[
        Path,
        typer.Argument(help="Run output folder (trajectory.tum, report.json, covariance.npz)."),
    ],
    truth: Annotated[
        Path, typer.Option("--truth", "-t", help="Simulation folder with truth.tum and truth.json.")
    ],
    out: Annotated[
        Path | None,
        typer.Option("--out", "-o", help="Where to write the JSON (default RUN/eval.json)."),
    ] = None,
    anomaly_tolerance: Annotated[
        float,
        typer.Option(
            "--anomaly-tolerance", min=0.0, help="Chainage tolerance of an anomaly match, metres."
        ),
    ] = 0.10,
    time_tolerance: Annotated[
        float,
        typer.Option(
            "--time-tolerance", min=0.0, help="Stamp tolerance pairing estimated and true poses, s."
        ),
    ] = 0.01,
) -> None:
    """Score a run against ground truth (trajectory, diameter, anomalies, covariance consistency)."""
    result = evaluate_run(
        run, truth, anomaly_tolerance_m=anomaly_tolerance, max_dt_s=time_tolerance
    )
    target = write_json(out if out is not None else run / "eval.json", result)
    show_summary(result, f"pipeslam eval: {run}")
    for note in result["notes"]:
        typer.echo(f"note: {note}", err=True)
    typer.echo(f"wrote {target}", err=True)


def show_summary(result: dict, title: str) -> None:
    """Print an evaluation as a table (rich on a terminal, aligned text otherwise)."""
    rows = summary_rows(result)
    if sys.stdout.isatty():
        from rich.console import Console
        from rich.table import Table

        table = Table(title=title, show_header=True)
        table.add_column("metric")
        table.add_column("value", justify="right")
        for name, value in rows:
            table.add_row(name, value)
        Console().print(table)
    else:
        width = max(len(name) for name, _ in rows)
        for name, value in rows:
            typer.echo(f"{name:<{width}}  {value}")
