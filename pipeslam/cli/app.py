"""The ``pipeslam`` command line: parses arguments, calls the library, maps errors.

Each command lives in its own module of this package as a function named
``command``; this module only registers them.  Library errors
(:class:`~pipeslam.errors.PipeslamError`) become one line on stderr and exit
code 2; usage errors exit 2 as well.
"""

from __future__ import annotations

import logging
import sys

import click
import typer

from pipeslam.errors import PipeslamError

__all__ = ["app", "main"]

app = typer.Typer(
    name="pipeslam",
    help="Pipe maps, trajectories, diameters and anomalies from pipe-inspection robot recordings.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)


_CHATTY_LIBRARIES = ("rosbags", "matplotlib", "PIL")


@app.callback()
def _root(
    verbose: bool = typer.Option(False, "--verbose", "-v", help="Log debug messages."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="Log errors only."),
) -> None:
    level = logging.DEBUG if verbose else logging.ERROR if quiet else logging.INFO
    logging.basicConfig(level=level, format="pipeslam: %(levelname)s: %(message)s", force=True)
    for library in _CHATTY_LIBRARIES:  # --verbose is pipeslam's own debug log, not theirs
        logging.getLogger(library).setLevel(logging.WARNING)


def _register() -> None:
    from pipeslam.cli import bench, demo, evaluate, fit, info, report, run, simulate

    app.command("info")(info.command)
    app.command("fit")(fit.command)
    app.command("demo")(demo.command)
    app.command("simulate")(simulate.command)
    app.command("run")(run.command)
    app.command("report")(report.command)
    app.command("eval")(evaluate.command)
    app.command("bench")(bench.command)


_register()


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script (which passes the result to ``sys.exit``)."""
    try:
        result = app(args=argv, standalone_mode=False)
    except PipeslamError as err:
        print(f"pipeslam: error: {err}", file=sys.stderr)
        return 2
    except click.exceptions.ClickException as err:  # usage errors and bad parameters
        err.show(file=sys.stderr)
        return 2
    except (click.exceptions.Abort, KeyboardInterrupt):
        print("pipeslam: interrupted", file=sys.stderr)
        return 130
    return result if isinstance(result, int) else 0
