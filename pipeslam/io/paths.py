"""Where a mission's recording and its ``mission.yaml`` are, and what kind of recording it is."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

import yaml

from pipeslam.errors import ConfigError, InputError
from pipeslam.io.logs import LOG_FILES

__all__ = ["MissionKind", "find_mission_config", "mission_kind", "resolve_mission_path"]

MissionKind = Literal["ros1", "ros2", "logs"]
_ROS2_SUFFIXES = (".db3", ".mcap")


def resolve_mission_path(path: Path) -> Path:
    """The recording inside a ``pipeslam simulate`` output folder, else ``path`` itself.

    A folder holding ``mission.bag`` (a file) or ``mission/`` (a ROS 2 bag or log
    folder) and no recording of its own resolves to that recording.
    """
    path = Path(path)
    if path.is_dir() and not (path / "metadata.yaml").exists():
        for name in ("mission.bag", "mission"):
            candidate = path / name
            if candidate.exists():
                return candidate
    return path


def mission_kind(path: Path) -> MissionKind:
    """``ros1`` for a ``.bag``; ``ros2`` for a bag folder, ``.db3`` or ``.mcap``; ``logs`` for CSV logs.

    Raises :class:`InputError` for a missing path or anything else.
    """
    if not path.exists():
        raise InputError(f"{path}: no such file or folder")
    if path.is_file():
        if path.suffix == ".bag":
            return "ros1"
        if path.suffix in _ROS2_SUFFIXES:
            return "ros2"
        raise InputError(
            f"{path}: not a mission (expected a .bag, .db3 or .mcap file, a ROS 2 bag folder "
            "or a folder of ring.csv/encoder.csv/imu.csv)"
        )
    if (path / "metadata.yaml").exists():
        return "ros2"
    if any((path / name).is_file() for name in LOG_FILES):
        return "logs"
    raise InputError(
        f"{path}: folder holds neither a ROS 2 bag (metadata.yaml) nor ring.csv/encoder.csv/imu.csv"
    )


def find_mission_config(path: Path) -> dict[str, Any] | None:
    """The parsed ``mission.yaml`` of a mission, or None when there is none.

    Looked for inside a mission folder (ROS 2 bag or log folder), then beside
    the recording (a ``.bag``/``.db3``/``.mcap`` file, or a folder inside a
    ``pipeslam simulate`` output).  A ``simulate`` output folder is accepted.
    """
    path = resolve_mission_path(Path(path))
    candidates = [path / "mission.yaml"] if path.is_dir() else []
    candidates.append(path.parent / "mission.yaml")
    found = next((c for c in candidates if c.is_file()), None)
    if found is None:
        return None
    try:
        data = yaml.safe_load(found.read_text()) or {}
    except yaml.YAMLError as err:
        raise ConfigError(f"{found}: not valid YAML ({err})") from err
    if not isinstance(data, dict):
        raise ConfigError(f"{found}: a mission config must be a mapping of sections")
    return data
