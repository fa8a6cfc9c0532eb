"""Reading a finished run's files back, for ``pipeslam report DIR``."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pipeslam.errors import InputError
from pipeslam.io.csv_columns import read_csv_columns

__all__ = ["RUN_FILES", "RunFiles", "load_run"]

RUN_FILES = (
    "report.json",
    "profile.csv",
    "centerline.csv",
    "keyframes.npz",
    "wall.npz",
    "config.yaml",
)


@dataclass(slots=True)
class RunFiles:
    """The data a report is drawn from: report.json, profile and centreline columns, npz arrays, config text."""

    run_dir: Path
    report: dict[str, Any]
    profile: dict[str, np.ndarray]
    centerline: dict[str, np.ndarray]
    keyframes: dict[str, np.ndarray]
    wall: dict[str, np.ndarray]
    config_text: str


def _read_npz(path: Path) -> dict[str, np.ndarray]:
    try:
        with np.load(path) as z:
            return {k: z[k] for k in z.files}
    except (OSError, ValueError) as err:
        raise InputError(f"{path}: cannot read ({err})") from err


def load_run(run_dir: Path | str) -> RunFiles:
    """Load the files of a finished run; :class:`InputError` names the first one missing or unreadable."""
    run = Path(run_dir)
    if not run.is_dir():
        raise InputError(f"{run}: not a directory (expected a finished pipeslam run)")
    for name in RUN_FILES:
        if not (run / name).is_file():
            raise InputError(f"{run / name}: missing; {run} is not a finished pipeslam run")
    try:
        report = json.loads((run / "report.json").read_text())
    except (OSError, ValueError) as err:
        raise InputError(f"{run / 'report.json'}: not valid JSON ({err})") from err
    return RunFiles(
        run_dir=run,
        report=report,
        profile=read_csv_columns(run / "profile.csv"),
        centerline=read_csv_columns(run / "centerline.csv"),
        keyframes=_read_npz(run / "keyframes.npz"),
        wall=_read_npz(run / "wall.npz"),
        config_text=(run / "config.yaml").read_text(),
    )
