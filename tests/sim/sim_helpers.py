"""Shared helpers of the simulator tests: small pipes and scenarios built inline."""

from __future__ import annotations

from typing import Any

from pipeslam.sim.scenario import Scenario


def scenario(sensor: str = "lidar", **overrides: Any) -> Scenario:
    """A short straight-pipe scenario; ``overrides`` replace top-level sections."""
    data: dict[str, Any] = {
        "name": "test",
        "sensor": sensor,
        "pipe": {"diameter_m": 0.3, "pieces": [{"kind": "straight", "length_m": 2.0}]},
        "robot": {"start_m": 0.3, "travel_m": 0.3, "speed_mps": 0.2, "ramp_s": 0.5, "standstill_s": 0.5},
        "lidar": {"points_per_second": 20000.0},
    }
    data.update(overrides)
    return Scenario.model_validate(data)
