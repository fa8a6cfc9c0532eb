"""Options shared by several commands."""

from __future__ import annotations

from pathlib import Path

import typer

CONFIG_OPTION = typer.Option(
    None, "--config", "-c", help="YAML config file (repeatable; later files win).", exists=False
)
SET_OPTION = typer.Option(
    None, "--set", "-s", help="Override one key: section.key=value (repeatable)."
)


def config_files(values: list[Path] | None) -> list[Path]:
    return list(values or [])


def overrides(values: list[str] | None) -> list[str]:
    return list(values or [])
