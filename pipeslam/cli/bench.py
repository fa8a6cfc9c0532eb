"""`pipeslam bench`: the methods side by side on the same missions."""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path
from typing import Annotated

import typer

from pipeslam.bench import (
    BENCH_METHODS,
    BenchRow,
    format_markdown,
    rows_as_dicts,
    rows_from_dicts,
    run_bench,
)
from pipeslam.cli.options import Overrides
from pipeslam.errors import InputError
from pipeslam.io.atomic import write_json, write_text


def _saved_rows(paths: list[Path]) -> list[BenchRow]:
    """Rows saved by an earlier `--json`."""
    rows: list[BenchRow] = []
    for path in paths:
        try:
            rows += rows_from_dicts(json.loads(path.read_text()))
        except (OSError, json.JSONDecodeError, TypeError, AttributeError) as err:
            raise InputError(
                f"--from-json {path}: not a pipeslam bench --json file ({err})"
            ) from err
    return rows


def command(
    scenarios: Annotated[
        list[str] | None,
        typer.Option("--scenarios", help="Scenario names or YAML files to simulate (repeatable)."),
    ] = None,
    methods: Annotated[
        list[str] | None,
        typer.Option(
            "--methods", help=f"Methods to compare (repeatable): {', '.join(BENCH_METHODS)}."
        ),
    ] = None,
    seeds: Annotated[
        int,
        typer.Option("--seeds", min=1, help="Number of seeds per scenario (means over them too)."),
    ] = 1,
    first_seed: Annotated[
        int, typer.Option("--first-seed", help="First seed (held out from tuning).")
    ] = 101,
    missions: Annotated[
        list[Path] | None,
        typer.Option(
            "--missions",
            help="Already simulated mission folders (with truth.json) to use as they are (repeatable).",
        ),
    ] = None,
    set_: Overrides = None,
    timeout: Annotated[
        float | None,
        typer.Option(
            "--timeout", min=1.0, help="Give up on one method's run after this many seconds."
        ),
    ] = None,
    work: Annotated[
        Path | None,
        typer.Option("--work", help="Keep missions and runs here (default: a temporary folder)."),
    ] = None,
    markdown: Annotated[
        Path | None, typer.Option("--markdown", help="Also write the table as Markdown.")
    ] = None,
    json_out: Annotated[
        Path | None, typer.Option("--json", help="Also write the rows as JSON.")
    ] = None,
    from_json: Annotated[
        list[Path] | None,
        typer.Option("--from-json", help="Only print the table of saved --json rows (repeatable)."),
    ] = None,
) -> None:
    """Run the methods on the same missions and print one table with ratios against the baselines."""
    command_line = "pipeslam " + " ".join(sys.argv[1:]) if len(sys.argv) > 1 else "pipeslam bench"
    if from_json:
        rows = _saved_rows(from_json)
    else:
        seed_list = list(range(first_seed, first_seed + seeds))
        default = [] if missions else ["lab", "sewer", "pirate"]
        with tempfile.TemporaryDirectory(prefix="pipeslam-bench-") as tmp:
            rows = run_bench(
                scenarios or default,
                methods or list(BENCH_METHODS),
                seed_list,
                work or Path(tmp),
                set_ or [],
                missions=missions or [],
                timeout_s=timeout,
            )
    table = format_markdown(rows, command_line)
    typer.echo(table)
    if markdown is not None:
        write_text(markdown, table)
    if json_out is not None:
        write_json(json_out, rows_as_dicts(rows))
