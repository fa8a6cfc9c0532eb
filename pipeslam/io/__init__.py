"""Readers and writers: missions (ROS 1/2 bags, CSV log folders), clouds, trajectories."""
