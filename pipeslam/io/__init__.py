"""Readers and writers: missions (ROS 1/2 bags, CSV log folders), clouds, trajectories."""

from pipeslam.io.writer import write_mission

__all__ = ["write_mission"]
