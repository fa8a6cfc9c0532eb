"""`pipeslam report DIR`: render DIR/report.html again from a finished run's files."""

from __future__ import annotations

import logging
from pathlib import Path

import typer

log = logging.getLogger(__name__)

RUN_DIR = typer.Argument(..., help="Output folder of a finished `pipeslam run`.")


def command(run_dir: Path = RUN_DIR) -> None:
    """Render DIR/report.html (and its plots) again from a finished run."""
    from pipeslam.report import rebuild_report

    path = rebuild_report(run_dir)
    log.info("wrote %s", path)
