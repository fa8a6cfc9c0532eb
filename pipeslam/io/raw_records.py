"""IMU, odometry and laser-ring records straight from serialised bytes, without rosbags objects.

rosbags deserialises a message into nested Python dataclasses (some tens of
microseconds for a ``sensor_msgs/Imu``); these messages have a fixed layout
after their header, so the few numbers pipeslam uses are read with one
``struct``/``numpy`` call instead:

- ROS 1: little-endian and packed.  ``std_msgs/Header`` is ``uint32 seq,
  uint32 sec, uint32 nsec, string frame_id`` (``uint32`` length + bytes).
- CDR (ROS 2): a 4-byte encapsulation header (``buf[1] == 1``: little-endian),
  then fields aligned to their size counted from byte 4.  The header is
  ``int32 sec, uint32 nanosec, string frame_id`` (length counts the NUL).

Each reader returns None when the bytes do not have the standard layout (a
length that does not add up), so the caller falls back to rosbags, which
gives the same values on a standard message and its own error on a damaged
one.  ROS 1 connections are taken only with the standard types' MD5
(:data:`ROS1_MD5`).

:func:`ros1_messages` reads a ROS 1 bag's message records straight from its
chunks, in rosbags' own order, without rosbags' per-record header objects.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator, Sequence
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

__all__ = ["ROS1_MD5", "imu_fields", "laserscan_fields", "odometry_fields", "ros1_messages"]

# md5sum of the standard message definitions (ROS 1 connection headers carry them)
ROS1_MD5 = {
    "sensor_msgs/msg/Imu": "6a62c6daae103f4ff57a132d6f95cec2",
    "nav_msgs/msg/Odometry": "cd5e73d190d741a2f92e81eda573aca7",
    "sensor_msgs/msg/LaserScan": "90c7ef2dc6895d81024acba2ac42f369",
}

# orientation 4, its covariance 9, angular velocity 3 + 9, linear acceleration 3 + 9
_IMU_DOUBLES = 37


def _after_header(buf: bytes, ros_version: Literal[1, 2]) -> tuple[str, int, int]:
    """``(endian, t_ns, offset)``: the header's stamp and the offset just after ``frame_id``."""
    if ros_version == 1:
        _seq, sec, nsec, n = struct.unpack_from("<IIII", buf, 0)
        return "<", sec * 1_000_000_000 + nsec, 16 + n
    endian = "<" if buf[1] == 1 else ">"
    sec, nsec, n = struct.unpack_from(f"{endian}iII", buf, 4)
    return endian, sec * 1_000_000_000 + nsec, 16 + n


def _align(offset: int, size: int, ros_version: Literal[1, 2]) -> int:
    """CDR aligns a field of ``size`` bytes to a multiple of it from byte 4; ROS 1 is packed."""
    if ros_version == 1:
        return offset
    return 4 + (offset - 4 + size - 1) // size * size


def _fits(buf: bytes, end: int, ros_version: Literal[1, 2]) -> bool:
    """ROS 1 messages end exactly at ``end``; CDR may add padding up to the next 8 bytes."""
    return len(buf) == end if ros_version == 1 else end <= len(buf) < end + 8


def imu_fields(buf: bytes, ros_version: Literal[1, 2]) -> tuple[int, tuple[float, ...]] | None:
    """``(t_ns, 37 doubles)`` of a ``sensor_msgs/Imu``: orientation x y z w, its covariance (9),
    angular velocity x y z (rad/s), its covariance, linear acceleration x y z (m/s²), its covariance."""
    try:
        endian, t_ns, offset = _after_header(buf, ros_version)
        offset = _align(offset, 8, ros_version)
        end = offset + 8 * _IMU_DOUBLES
        if not _fits(buf, end, ros_version):
            return None
        return t_ns, struct.unpack_from(f"{endian}{_IMU_DOUBLES}d", buf, offset)
    except (struct.error, IndexError):
        return None


def odometry_fields(
    buf: bytes, ros_version: Literal[1, 2]
) -> tuple[int, tuple[float, float, float], float] | None:
    """``(t_ns, pose.pose.position (x, y, z) m, twist.twist.linear.x m/s)`` of a ``nav_msgs/Odometry``."""
    try:
        endian, t_ns, offset = _after_header(buf, ros_version)
        offset = _align(offset, 4, ros_version)
        (n,) = struct.unpack_from(f"{endian}I", buf, offset)  # child_frame_id
        offset = _align(offset + 4 + n, 8, ros_version)
        # pose: position 3, orientation 4, covariance 36; twist: linear 3, angular 3, covariance 36
        end = offset + 8 * (43 + 42)
        if not _fits(buf, end, ros_version):
            return None
        x, y, z = struct.unpack_from(f"{endian}3d", buf, offset)
        (vx,) = struct.unpack_from(f"{endian}d", buf, offset + 8 * 43)
        return t_ns, (x, y, z), vx
    except (struct.error, IndexError):
        return None


def laserscan_fields(
    buf: bytes, ros_version: Literal[1, 2]
) -> tuple[int, float, float, NDArray[np.float64]] | None:
    """``(t_ns, angle_min rad, angle_increment rad, ranges (N,) float64)`` of a ``sensor_msgs/LaserScan``."""
    try:
        endian, t_ns, offset = _after_header(buf, ros_version)
        offset = _align(offset, 4, ros_version)
        angle_min, _angle_max, increment = struct.unpack_from(f"{endian}3f", buf, offset)
        # angle_min, angle_max, angle_increment, time_increment, scan_time, range_min, range_max
        offset += 4 * 7
        (n,) = struct.unpack_from(f"{endian}I", buf, offset)
        ranges_at = offset + 4
        (m,) = struct.unpack_from(f"{endian}I", buf, ranges_at + 4 * n)  # intensities
        if not _fits(buf, ranges_at + 4 * n + 4 + 4 * m, ros_version):
            return None
        ranges = np.frombuffer(buf, dtype=f"{endian}f4", count=n, offset=ranges_at)
        return t_ns, angle_min, increment, ranges.astype(np.float64)
    except (struct.error, IndexError, ValueError):
        return None


_U32 = struct.Struct("<I")
_OP_MSGDATA, _OP_CONNECTION = 2, 7
_CHUNK_CACHE = 4  # decompressed chunks kept while messages of overlapping chunks interleave


def ros1_messages(connections: Sequence[Any]) -> Iterator[tuple[Any, int, bytes]] | None:
    """``(connection, t_ns, raw)`` of a ROS 1 bag's messages on ``connections``, or None.

    The same messages in the same order as rosbags' ``Reader.messages`` on one
    ROS 1 bag (its indexes, already read when the bag was opened: time order,
    ties by the order of ``connections`` and then by index order), but each
    chunk is decompressed once and each record's header is read with
    ``struct`` (op, conn) instead of rosbags' ``Header`` objects.  None when
    the connections are not all of one open rosbags ROS 1 reader (ROS 2, or
    several bags): the caller then reads through rosbags.
    """
    from rosbags.rosbag1 import Reader as Ros1Reader

    owners = {id(c.owner): c.owner for c in connections}
    if len(owners) != 1:
        return None
    owner = next(iter(owners.values()))
    if not isinstance(owner, Ros1Reader) or owner.bio is None:
        return None
    return _ros1_stream(owner, connections)


def _ros1_stream(owner: Any, connections: Sequence[Any]) -> Iterator[tuple[Any, int, bytes]]:
    entries = [owner.indexes.get(c.id, []) for c in connections]
    times = np.array([e.time for idx in entries for e in idx], dtype=np.int64)
    order = np.argsort(times, kind="stable").tolist()  # ties keep connection, then index order
    chunk_pos = [e.chunk_pos for idx in entries for e in idx]
    offsets = [e.offset for idx in entries for e in idx]
    by_id = {c.id: c for c in connections}
    time_list = times.tolist()
    cache: dict[int, bytes] = {}
    for i in order:
        pos = chunk_pos[i]
        buf = cache.get(pos)
        if buf is None:
            chunk = owner.chunks[pos]
            owner.bio.seek(chunk.datapos)
            buf = chunk.decompressor(owner.bio.read(chunk.datasize))
            if len(cache) >= _CHUNK_CACHE:
                del cache[next(iter(cache))]
            cache[pos] = buf
        offset = offsets[i]
        while True:  # connection records may precede the message data
            op, conn, start, size = _record(buf, offset)
            if op != _OP_CONNECTION:
                break
            offset = start + size
        if op != _OP_MSGDATA or conn not in by_id or start + size > len(buf):
            raise ValueError(f"chunk at byte {pos}: no message data record at offset {offset}")
        yield by_id[conn], time_list[i], buf[start : start + size]


def _record(buf: bytes, offset: int) -> tuple[int | None, int | None, int, int]:
    """``(op, conn, data start, data size)`` of the ROS 1 record at ``offset`` of a chunk.

    A record is ``uint32 header_len, header, uint32 data_len, data``; the
    header is fields ``uint32 len, name=value``.
    """
    (header_len,) = _U32.unpack_from(buf, offset)
    at, end = offset + 4, offset + 4 + header_len
    op = conn = None
    while at < end:
        (n,) = _U32.unpack_from(buf, at)
        name, _, value = buf[at + 4 : at + 4 + n].partition(b"=")
        if name == b"op":
            op = value[0]
        elif name == b"conn":
            (conn,) = _U32.unpack_from(value)
        at += 4 + n
    (size,) = _U32.unpack_from(buf, end)
    return op, conn, end + 4, size
