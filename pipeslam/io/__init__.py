"""Readers and writers: missions (ROS 1/2 bags, CSV log folders), clouds, trajectories.

```python
with open_mission(path, config) as mission:   # .bag | ROS 2 folder | .db3 | .mcap | log folder
    mission.streams                             # list[StreamInfo] with roles
    for msg in mission.messages({Role.LIDAR, Role.IMU}):
        ...                                     # time-ordered, streaming
```
"""

from pipeslam.io.mission import Mission, open_mission
from pipeslam.io.paths import find_mission_config, resolve_mission_path
from pipeslam.io.writer import write_mission

__all__ = [
    "Mission",
    "find_mission_config",
    "open_mission",
    "resolve_mission_path",
    "write_mission",
]
