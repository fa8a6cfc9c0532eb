"""Livox ``CustomMsg`` frames to and from raw ROS 1 / CDR bytes, without per-point Python.

A ``CustomMsg`` is ``header, uint64 timebase, uint32 point_num, uint8 lidar_id,
uint8[3] rsvd, CustomPoint[] points`` with ``CustomPoint = uint32 offset_time
(ns after timebase), float32 x, y, z, uint8 reflectivity, tag, line``.
Deserialising it with rosbags would build one Python object per point, so the
point array is read and written here as one numpy structured array:

- ROS 1 serialisation is packed: each point is 19 bytes.
- CDR (ROS 2) aligns each point's ``uint32`` to 4 bytes: a 20-byte stride,
  the last point without its trailing pad byte.

The header (everything before the points) is serialised by rosbags.  Point
time is ``timebase + offset_time``; the record's ``point_offset_ns`` is that
minus the header stamp, so a frame whose header stamp is not its first point
is read back exactly.
"""

from __future__ import annotations

import struct
from typing import Literal

import numpy as np

from pipeslam.errors import InputError
from pipeslam.io.rosmsgs import header, typestore_for
from pipeslam.types import LidarScan

__all__ = ["decode_livox", "encode_livox"]

_NAMES = ["offset_time", "x", "y", "z", "reflectivity", "tag", "line"]
_OFFSETS = [0, 4, 8, 12, 16, 17, 18]


def _point_dtype(ros_version: Literal[1, 2], endian: str = "<") -> np.dtype:
    formats = [f"{endian}u4", f"{endian}f4", f"{endian}f4", f"{endian}f4", "u1", "u1", "u1"]
    itemsize = 19 if ros_version == 1 else 20
    return np.dtype(
        {"names": _NAMES, "formats": formats, "offsets": _OFFSETS, "itemsize": itemsize}
    )


def encode_livox(
    scan: LidarScan, msgtype: str, ros_version: Literal[1, 2], frame_id: str = "lidar"
) -> bytes:
    """Serialise ``scan`` as a Livox ``CustomMsg`` of ``msgtype`` (ROS 1 bytes or CDR).

    ``timebase = t_ns + min(0, min offset)``, so ``offset_time`` (uint32 ns)
    is never negative.  Reflectivity is rounded and clipped to 0..255; a
    missing tag, line or reflectivity is written as 0.
    """
    store = typestore_for(ros_version)
    n = len(scan)
    offsets = np.asarray(scan.point_offset_ns, dtype=np.int64)
    base_shift = int(min(0, offsets.min())) if n else 0
    rel = offsets - base_shift
    if n and rel.max() > np.iinfo(np.uint32).max:
        raise InputError(
            f"LiDAR frame at {scan.t_ns} ns spans more than 4.29 s: too long for Livox offset_time"
        )
    cls = store.types[msgtype]
    msg = cls(
        header=header(store, scan.t_ns, frame_id),
        timebase=scan.t_ns + base_shift,
        point_num=n,
        lidar_id=0,
        rsvd=np.zeros(3, dtype=np.uint8),
        points=[],
    )
    if ros_version == 1:
        head = bytearray(store.serialize_ros1(msg, msgtype))
    else:
        head = bytearray(store.serialize_cdr(msg, msgtype))
    pts = np.zeros(n, dtype=_point_dtype(ros_version))
    pts["offset_time"] = rel
    for i, axis in enumerate("xyz"):
        pts[axis] = scan.points[:, i]
    if scan.reflectivity is not None:
        pts["reflectivity"] = np.clip(np.rint(scan.reflectivity), 0, 255)
    if scan.tag is not None:
        pts["tag"] = scan.tag
    if scan.line is not None:
        pts["line"] = scan.line
    head[-4:] = struct.pack("<I", n)
    body = pts.tobytes()
    if ros_version == 2 and n:
        body = body[:-1]  # CDR has no padding after the last element
    return bytes(head) + body


def decode_livox(raw: bytes | memoryview, ros_version: Literal[1, 2], topic: str = "") -> LidarScan:
    """Decode a serialised Livox ``CustomMsg`` (either driver) into a :class:`LidarScan`.

    Points (float64 metres, lidar frame) with a non-finite coordinate are
    dropped and counted in ``dropped_nan``.
    """
    buf = bytes(raw)
    try:
        if ros_version == 1:
            endian, base = "<", 0
            sec, nsec, flen = struct.unpack_from("<4xIII", buf, 0)
            pos = 16 + flen
        else:
            endian = "<" if buf[1] == 1 else ">"
            base = 4
            sec, nsec, flen = struct.unpack_from(f"{endian}iII", buf, base)
            pos = 12 + flen
            pos = (pos + 7) // 8 * 8
        (timebase,) = struct.unpack_from(f"{endian}Q", buf, base + pos)
        (n,) = struct.unpack_from(f"{endian}I", buf, base + pos + 16)
        start = base + pos + 20
    except struct.error as err:
        raise InputError(
            f"{topic}: Livox CustomMsg too short to hold its header ({len(buf)} bytes)"
        ) from err
    dtype = _point_dtype(ros_version, endian)
    need = dtype.itemsize * n
    data = buf[start:]
    if ros_version == 2 and n and len(data) == need - 1:
        data = data + b"\0"
    if len(data) < need:
        raise InputError(
            f"{topic}: Livox CustomMsg says {n} points but holds {len(data)} bytes of points"
        )
    pts = np.frombuffer(data, dtype=dtype, count=n)
    t_ns = sec * 1_000_000_000 + nsec
    xyz = np.stack([pts["x"], pts["y"], pts["z"]], axis=1).astype(np.float64)
    keep = np.isfinite(xyz).all(axis=1)
    pts = pts[keep]
    offset = pts["offset_time"].astype(np.int64) + (int(timebase) - t_ns)
    return LidarScan(
        t_ns=t_ns,
        points=xyz[keep],
        point_offset_ns=offset,
        reflectivity=pts["reflectivity"].astype(np.float32),
        tag=pts["tag"].astype(np.uint8),
        line=pts["line"].astype(np.uint8),
        dropped_nan=int(n - keep.sum()),
    )
