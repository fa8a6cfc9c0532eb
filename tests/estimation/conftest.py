"""Short simulated ring missions, written once per session into a tmp dir."""

from __future__ import annotations

from pathlib import Path

import pytest

from pipeslam.sim import load_scenario, write_simulation


def _simulate(root: Path, name: str, seed: int, overrides: list[str]) -> Path:
    return write_simulation(load_scenario("pirate", overrides), root / name, seed=seed)


@pytest.fixture(scope="session")
def ring_straight(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """1 m of straight 118 mm pipe with a laser-ring rig (seed 21), at 0.2 m/s."""
    root = tmp_path_factory.mktemp("ring_straight")
    return _simulate(root, "mission", 21, ["robot.travel_m=1.0", "robot.speed_mps=0.2", "robot.stops=[]"])


@pytest.fixture(scope="session")
def ring_elbow(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The ring rig through the 90° elbow: 0.5 m before it to ~0.45 m after (seed 22)."""
    root = tmp_path_factory.mktemp("ring_elbow")
    return _simulate(
        root, "mission", 22, ["robot.start_m=1.1", "robot.travel_m=1.2", "robot.speed_mps=0.2", "robot.stops=[]"]
    )


@pytest.fixture(scope="session")
def ring_off_axis(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """0.6 m of straight pipe with the base 14 mm below the axis and rolled 4° (seed 23)."""
    root = tmp_path_factory.mktemp("ring_off_axis")
    return _simulate(
        root,
        "mission",
        23,
        ["robot.travel_m=0.6", "robot.speed_mps=0.2", "robot.stops=[]", "robot.base_height_m=0.045", "robot.roll_deg=4.0"],
    )


@pytest.fixture(scope="session")
def lidar_straight(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """0.4 m of the 45 cm LiDAR lab pipe (skewed robot, open end), seed 24."""
    root = tmp_path_factory.mktemp("lidar_straight")
    return write_simulation(load_scenario("lab", ["robot.travel_m=0.4"]), root / "mission", seed=24)
