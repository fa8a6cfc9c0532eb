"""Fixtures shared by every test package."""

from __future__ import annotations

from pathlib import Path

import pytest
from shared_paths import REAL_DATA


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """``shared/data/real`` beside the repository (see ``shared_paths``): real recordings by
    others, read in place (skip if absent)."""
    path = REAL_DATA
    if not path.is_dir():
        pytest.skip(f"real recordings not found at {path}")
    return path


@pytest.fixture(scope="session")
def replay_sensors():
    """A function ``(simulation, config) -> (scan records, DeadReckoning)``: a simulated
    mission's LiDAR scans / ring frames in time order, and the dead reckoning its own
    encoder and IMU give (the inputs ``pipeslam run --method`` hands a baseline)."""
    from pipeslam.sim.replay import replay_sensors

    return replay_sensors
