"""Options shared by several commands (``Annotated`` aliases, so signatures stay plain)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

ConfigFiles = Annotated[
    list[Path] | None, typer.Option("--config", "-c", help="YAML config file (repeatable; later files win).")
]
Overrides = Annotated[
    list[str] | None, typer.Option("--set", "-s", help="Override one key: section.key=value (repeatable).")
]

# the same as defaults, for commands written in the default-value style
CONFIG_OPTION = typer.Option(None, "--config", "-c", help="YAML config file (repeatable; later files win).")
SET_OPTION = typer.Option(None, "--set", "-s", help="Override one key: section.key=value (repeatable).")


def config_files(values: list[Path] | None) -> list[Path]:
    return list(values or [])


def overrides(values: list[str] | None) -> list[str]:
    return list(values or [])
