"""ROS message types pipeslam reads and writes: typestores and roles by message type.

rosbags ships the standard messages (``sensor_msgs``, ``nav_msgs``…) in its
ROS 1 Noetic and ROS 2 Humble typestores; the Livox driver messages
(``livox_ros_driver/msg/CustomMsg`` and ``livox_ros_driver2/msg/CustomMsg``,
same layout) are registered here from their ``.msg`` text.  Type names are
rosbags' normalised ``package/msg/Name`` form for both ROS versions.
"""

from __future__ import annotations

from functools import cache
from typing import Any, Literal

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from pipeslam.types import Role

__all__ = [
    "LIVOX_MSGTYPES",
    "ROLE_BY_MSGTYPE",
    "header",
    "role_of",
    "stamp_ns",
    "typestore_for",
]

LIVOX_PACKAGES = ("livox_ros_driver", "livox_ros_driver2")
LIVOX_MSGTYPES = frozenset(f"{pkg}/msg/CustomMsg" for pkg in LIVOX_PACKAGES)

_CUSTOM_POINT = """\
uint32 offset_time
float32 x
float32 y
float32 z
uint8 reflectivity
uint8 tag
uint8 line
"""

_CUSTOM_MSG = """\
std_msgs/Header header
uint64 timebase
uint32 point_num
uint8 lidar_id
uint8[3] rsvd
CustomPoint[] points
"""

ROLE_BY_MSGTYPE: dict[str, Role] = {
    "sensor_msgs/msg/PointCloud2": Role.LIDAR,
    **{t: Role.LIDAR for t in LIVOX_MSGTYPES},
    "sensor_msgs/msg/LaserScan": Role.RING,
    "sensor_msgs/msg/Imu": Role.IMU,
    "nav_msgs/msg/Odometry": Role.ENCODER,
    "sensor_msgs/msg/JointState": Role.ENCODER,
    "sensor_msgs/msg/Image": Role.CAMERA,
    "sensor_msgs/msg/CompressedImage": Role.CAMERA,
}


def role_of(msgtype: str) -> Role:
    """The role a stream of ``msgtype`` plays (``Role.UNUSED`` for any other type).

    Accepts ``pkg/msg/Name`` and the ROS 1 spelling ``pkg/Name``.
    """
    pkg, _, name = msgtype.rpartition("/")
    if "/msg" not in pkg and pkg:
        msgtype = f"{pkg}/msg/{name}"
    return ROLE_BY_MSGTYPE.get(msgtype, Role.UNUSED)


@cache
def typestore_for(ros_version: Literal[1, 2]) -> Typestore:
    """The Noetic (1) or Humble (2) typestore with both Livox drivers' messages registered."""
    store = get_typestore(Stores.ROS1_NOETIC if ros_version == 1 else Stores.ROS2_HUMBLE)
    types: dict[str, Any] = {}
    for pkg in LIVOX_PACKAGES:
        types.update(get_types_from_msg(_CUSTOM_POINT, f"{pkg}/msg/CustomPoint"))
        types.update(get_types_from_msg(_CUSTOM_MSG, f"{pkg}/msg/CustomMsg"))
    store.register(types)
    return store


def header(store: Typestore, t_ns: int, frame_id: str) -> Any:
    """A ``std_msgs/Header`` of ``store`` stamped ``t_ns`` (ROS 1 headers get ``seq`` 0)."""
    sec, nsec = divmod(int(t_ns), 1_000_000_000)
    time = store.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec)
    cls: Any = store.types["std_msgs/msg/Header"]
    if "seq" in cls.__dataclass_fields__:
        return cls(seq=0, stamp=time, frame_id=frame_id)
    return cls(stamp=time, frame_id=frame_id)


def stamp_ns(msg_header: Any) -> int:
    """Integer nanoseconds of a deserialised header's stamp."""
    return int(msg_header.stamp.sec) * 1_000_000_000 + int(msg_header.stamp.nanosec)
