"""Fixtures writing truth and run folders into the test's tmp dir."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from pipeslam.io.tum import write_tum
from pipeslam.types import Trajectory


@pytest.fixture
def write_truth(tmp_path: Path) -> Callable[..., Path]:
    """Write truth.tum and truth.json into ``tmp_path/<name>``; returns the folder."""

    def _write(truth: Trajectory, doc: dict[str, Any], name: str = "truth") -> Path:
        folder = tmp_path / name
        folder.mkdir()
        write_tum(folder / "truth.tum", truth)
        (folder / "truth.json").write_text(json.dumps(doc))
        return folder

    return _write


@pytest.fixture
def write_run(tmp_path: Path) -> Callable[..., Path]:
    """Write trajectory.tum, report.json and (when the trajectory has them) covariance.npz."""

    def _write(est: Trajectory, report: dict[str, Any], name: str = "run") -> Path:
        folder = tmp_path / name
        folder.mkdir()
        write_tum(folder / "trajectory.tum", est)
        (folder / "report.json").write_text(json.dumps(report))
        if est.covariance is not None:
            np.savez(folder / "covariance.npz", t=est.t_ns * 1e-9, cov=est.covariance)
        return folder

    return _write
