"""`pipeslam bench`: the methods side by side on the same simulated missions."""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import typer

from pipeslam.bench import BENCH_METHODS, format_markdown, rows_as_dicts, run_bench
from pipeslam.io.atomic import write_json, write_text


def command(
    scenarios: list[str] = typer.Option(["lab", "sewer", "pirate"], "--scenarios", help="Scenario names or YAML files (repeatable)."),
    methods: list[str] = typer.Option(list(BENCH_METHODS), "--methods", help="Methods to compare (repeatable)."),
    seeds: int = typer.Option(1, "--seeds", min=1, help="Number of seeds per scenario (seeds 1..N)."),
    first_seed: int = typer.Option(101, "--first-seed", help="First seed (held out from tuning by default)."),
    set_: list[str] = typer.Option(None, "--set", "-s", help="Scenario override key=value (repeatable)."),
    work: Path = typer.Option(None, "--work", help="Keep missions and runs here (default: a temporary folder)."),
    markdown: Path = typer.Option(None, "--markdown", help="Also write the table as Markdown to this file."),
    json_out: Path = typer.Option(None, "--json", help="Also write the rows as JSON to this file."),
) -> None:
    """Run the methods on the same missions and print one table with ratios against the baselines."""
    seed_list = list(range(first_seed, first_seed + seeds))
    command_line = "pipeslam bench " + " ".join(sys.argv[2:]) if len(sys.argv) > 2 else "pipeslam bench"
    with tempfile.TemporaryDirectory(prefix="pipeslam-bench-") as tmp:
        work_dir = work or Path(tmp)
        rows = run_bench(scenarios, methods, seed_list, work_dir, set_ or [])
    table = format_markdown(rows, command_line)
    typer.echo(table)
    if markdown is not None:
        write_text(markdown, table)
    if json_out is not None:
        write_json(json_out, rows_as_dicts(rows))
