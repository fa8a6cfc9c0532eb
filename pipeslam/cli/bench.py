"""`pipeslam bench`: the methods side by side on the same simulated missions."""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path
from typing import Annotated

import typer

from pipeslam.bench import BENCH_METHODS, format_markdown, rows_as_dicts, run_bench
from pipeslam.cli.options import Overrides
from pipeslam.io.atomic import write_json, write_text


def command(
    scenarios: Annotated[
        list[str] | None, typer.Option("--scenarios", help="Scenario names or YAML files (repeatable).")
    ] = None,
    methods: Annotated[
        list[str] | None, typer.Option("--methods", help=f"Methods to compare (repeatable): {', '.join(BENCH_METHODS)}.")
    ] = None,
    seeds: Annotated[int, typer.Option("--seeds", min=1, help="Number of seeds per scenario.")] = 1,
    first_seed: Annotated[int, typer.Option("--first-seed", help="First seed (held out from tuning).")] = 101,
    set_: Overrides = None,
    work: Annotated[
        Path | None, typer.Option("--work", help="Keep missions and runs here (default: a temporary folder).")
    ] = None,
    markdown: Annotated[Path | None, typer.Option("--markdown", help="Also write the table as Markdown.")] = None,
    json_out: Annotated[Path | None, typer.Option("--json", help="Also write the rows as JSON.")] = None,
) -> None:
    """Run the methods on the same missions and print one table with ratios against the baselines."""
    seed_list = list(range(first_seed, first_seed + seeds))
    command_line = "pipeslam " + " ".join(sys.argv[1:]) if len(sys.argv) > 1 else "pipeslam bench"
    with tempfile.TemporaryDirectory(prefix="pipeslam-bench-") as tmp:
        work_dir = work or Path(tmp)
        rows = run_bench(scenarios or ["lab", "sewer", "pirate"], methods or list(BENCH_METHODS),
                         seed_list, work_dir, set_ or [])
    table = format_markdown(rows, command_line)
    typer.echo(table)
    if markdown is not None:
        write_text(markdown, table)
    if json_out is not None:
        write_json(json_out, rows_as_dicts(rows))
