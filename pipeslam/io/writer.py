"""Write a mission: ROS 1 ``.bag``, ROS 2 bag folder (sqlite3 or mcap), or CSV log folder.

Messages are streamed from the caller's iterable (never collected), each
serialised as it comes; one connection per topic is added when the topic first
appears.  Output goes to a temporary name beside ``path`` and is renamed onto
it at the end, so an interrupted write never leaves a half mission behind
(an existing mission at ``path`` is replaced).

Record → message (header stamp and bag time = the record's ``t_ns``):
``LidarScan`` → Livox ``CustomMsg`` or ``PointCloud2`` (layouts in
:mod:`pipeslam.io.livox`, :mod:`pipeslam.io.pointcloud2`); ``RingFrame`` →
``LaserScan``; ``ImuSample`` → ``Imu``; ``EncoderSample`` → ``Odometry`` or
``JointState`` (layouts in :mod:`pipeslam.io.records`).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import IO, Any, Literal

from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2

from pipeslam.errors import InputError
from pipeslam.io import logs
from pipeslam.io.livox import encode_livox
from pipeslam.io.pointcloud2 import encode_pointcloud2
from pipeslam.io.records import imu_to_msg, joint_state_to_msg, odometry_to_msg, ring_to_msg
from pipeslam.io.rosmsgs import LIVOX_MSGTYPES, typestore_for
from pipeslam.types import EncoderSample, ImageRef, ImuSample, LidarScan, Message, RingFrame

__all__ = ["write_mission"]

MissionFormat = Literal["ros1", "ros2", "mcap", "logs"]
_LIDAR_TYPES = {*LIVOX_MSGTYPES, "sensor_msgs/msg/PointCloud2"}
_ENCODER_TYPES = {"nav_msgs/msg/Odometry", "sensor_msgs/msg/JointState"}


class _Serialiser:
    """Turns records into (msgtype, bytes) for one ROS version, keeping per-topic encoder state."""

    def __init__(
        self,
        ros_version: Literal[1, 2],
        lidar_msgtype: str,
        encoder_msgtype: str,
        wheel_radius_m: float | None,
        ring_invalid_value: float,
    ) -> None:
        self.ros_version: Literal[1, 2] = ros_version
        self.store = typestore_for(ros_version)
        self.lidar_msgtype = lidar_msgtype
        self.encoder_msgtype = encoder_msgtype
        self.wheel_radius_m = wheel_radius_m
        self.invalid_value = ring_invalid_value
        self._last_encoder: dict[str, EncoderSample] = {}

    def _bytes(self, msg: Any, msgtype: str) -> bytes:
        if self.ros_version == 1:
            return bytes(self.store.serialize_ros1(msg, msgtype))
        return bytes(self.store.serialize_cdr(msg, msgtype))

    def __call__(self, message: Message) -> tuple[str, bytes]:
        rec = message.record
        if isinstance(rec, LidarScan):
            if self.lidar_msgtype in LIVOX_MSGTYPES:
                return self.lidar_msgtype, encode_livox(rec, self.lidar_msgtype, self.ros_version)
            msgtype = "sensor_msgs/msg/PointCloud2"
            return msgtype, self._bytes(encode_pointcloud2(rec, self.ros_version), msgtype)
        if isinstance(rec, RingFrame):
            msgtype = "sensor_msgs/msg/LaserScan"
            return msgtype, self._bytes(ring_to_msg(rec, self.store, self.invalid_value), msgtype)
        if isinstance(rec, ImuSample):
            msgtype = "sensor_msgs/msg/Imu"
            return msgtype, self._bytes(imu_to_msg(rec, self.store), msgtype)
        if isinstance(rec, EncoderSample):
            return self.encoder_msgtype, self._bytes(
                self._encoder(message.topic, rec), self.encoder_msgtype
            )
        if isinstance(rec, ImageRef):
            raise InputError(
                f"{message.topic}: camera ImageRef records hold no pixels and cannot be written"
            )
        raise InputError(f"{message.topic}: cannot write a record of type {type(rec).__name__}")

    def _encoder(self, topic: str, rec: EncoderSample) -> Any:
        if self.encoder_msgtype == "sensor_msgs/msg/JointState":
            assert self.wheel_radius_m is not None  # checked by write_mission
            return joint_state_to_msg(rec.t_ns, rec.distance_m / self.wheel_radius_m, self.store)
        last = self._last_encoder.get(topic)
        self._last_encoder[topic] = rec
        dt = (rec.t_ns - last.t_ns) * 1e-9 if last is not None else 0.0
        speed = (rec.distance_m - last.distance_m) / dt if last is not None and dt > 0 else 0.0
        return odometry_to_msg(rec.t_ns, rec.distance_m, speed, self.store)


def _write_bag(
    tmp: Path, fmt: MissionFormat, messages: Iterable[Message], serialise: _Serialiser
) -> None:
    writer: Any
    if fmt == "ros1":
        writer = Writer1(tmp)
    else:
        plugin = StoragePlugin.MCAP if fmt == "mcap" else StoragePlugin.SQLITE3
        writer = Writer2(tmp, version=8, storage_plugin=plugin)
    connections: dict[str, Any] = {}
    with writer:
        for message in messages:
            msgtype, data = serialise(message)
            conn = connections.get(message.topic)
            if conn is None:
                conn = writer.add_connection(message.topic, msgtype, typestore=serialise.store)
                connections[message.topic] = conn
            elif conn.msgtype != msgtype:
                raise InputError(
                    f"{message.topic}: records of two message types ({conn.msgtype}, {msgtype})"
                )
            writer.write(conn, int(message.t_ns), data)


def _write_logs(
    folder: Path, messages: Iterable[Message], ticks_per_m: float, invalid_value: float
) -> None:
    writers: dict[type, tuple[str, Callable[[IO[str], Any, bool], None]]] = {
        RingFrame: (
            "ring.csv",
            lambda fh, rec, first: logs.write_ring_row(fh, rec, invalid_value, first),
        ),
        EncoderSample: (
            "encoder.csv",
            lambda fh, rec, first: logs.write_encoder_row(fh, rec, ticks_per_m, first),
        ),
        ImuSample: ("imu.csv", logs.write_imu_row),
    }
    folder.mkdir()
    handles: dict[str, IO[str]] = {}
    try:
        for message in messages:
            entry = writers.get(type(message.record))
            if entry is None:
                raise InputError(
                    f"{message.topic}: a log folder holds ring, encoder and IMU rows only, "
                    f"not {type(message.record).__name__}"
                )
            name, write_row = entry
            first = name not in handles
            if first:
                handles[name] = (folder / name).open("w")
            write_row(handles[name], message.record, first)
    finally:
        for fh in handles.values():
            fh.close()


def write_mission(
    path: Path,
    fmt: MissionFormat,
    messages: Iterable[Message],
    *,
    lidar_msgtype: str = "livox_ros_driver2/msg/CustomMsg",
    encoder_msgtype: str = "nav_msgs/msg/Odometry",
    ticks_per_m: float | None = None,
    wheel_radius_m: float | None = None,
    ring_invalid_value: float = 100.0,
) -> Path:
    """Write ``messages`` (time-ordered :class:`~pipeslam.types.Message` values) as a mission.

    Parameters
    ----------
    path : Path
        The ``.bag`` file (``ros1``) or the folder (``ros2`` sqlite3 ``.db3``,
        ``mcap``, ``logs``) to create; an existing one is replaced atomically.
    fmt : {"ros1", "ros2", "mcap", "logs"}
    messages : iterable of Message
        Consumed once, streaming.  ``logs`` accepts ring, encoder and IMU
        records only (a LiDAR record → :class:`InputError`).
    lidar_msgtype : str
        ``livox_ros_driver/msg/CustomMsg``, ``livox_ros_driver2/msg/CustomMsg``
        or ``sensor_msgs/msg/PointCloud2``.
    encoder_msgtype : str
        ``nav_msgs/msg/Odometry`` or ``sensor_msgs/msg/JointState`` (needs
        ``wheel_radius_m``: angle = distance / radius).
    ticks_per_m : float, optional
        Needed for ``logs``: ``encoder.csv`` ticks = round(distance · ticks_per_m).
    ring_invalid_value : float
        Written where a ring radius is NaN (no laser seen).

    Returns
    -------
    Path
        ``path``.
    """
    path = Path(path)
    if fmt not in ("ros1", "ros2", "mcap", "logs"):
        raise InputError(f"{path}: unknown mission format {fmt!r} (ros1, ros2, mcap, logs)")
    if lidar_msgtype not in _LIDAR_TYPES:
        raise InputError(
            f"{path}: lidar_msgtype {lidar_msgtype!r} is not one of {sorted(_LIDAR_TYPES)}"
        )
    if encoder_msgtype not in _ENCODER_TYPES:
        raise InputError(
            f"{path}: encoder_msgtype {encoder_msgtype!r} is not one of {sorted(_ENCODER_TYPES)}"
        )
    if encoder_msgtype == "sensor_msgs/msg/JointState" and not wheel_radius_m:
        raise InputError(f"{path}: writing JointState encoder messages needs wheel_radius_m")
    if fmt == "logs" and not ticks_per_m:
        raise InputError(f"{path}: writing a log folder needs ticks_per_m for encoder.csv")
    path.parent.mkdir(parents=True, exist_ok=True)
    scratch = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))
    tmp = scratch / path.name
    try:
        if fmt == "logs":
            assert ticks_per_m is not None
            _write_logs(tmp, messages, ticks_per_m, ring_invalid_value)
        else:
            serialise = _Serialiser(
                1 if fmt == "ros1" else 2,
                lidar_msgtype,
                encoder_msgtype,
                wheel_radius_m,
                ring_invalid_value,
            )
            _write_bag(tmp, fmt, messages, serialise)
        if path.is_dir() and not path.is_symlink():
            os.replace(path, scratch / ".old")
        os.replace(tmp, path)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return path
