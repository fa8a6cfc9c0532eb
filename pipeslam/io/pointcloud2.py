"""``sensor_msgs/PointCloud2`` to and from :class:`~pipeslam.types.LidarScan`, vectorised.

Decoding builds one numpy structured dtype from the message's ``fields``
(name, offset, datatype, count), ``point_step`` (padding included) and
``is_bigendian``, views ``data`` through it (row by row via ``row_step`` for
organised clouds, ``height > 1``) and drops points with a non-finite x, y or z.

Per-point time is taken from the first present of ``timestamp``,
``offset_time``, ``t``, ``time`` or ``time_sec`` + ``time_nsec``.  Each has a
default reading: ``timestamp`` and ``time_sec``/``time_nsec`` are absolute,
the others relative to the header stamp.  Integer fields are nanoseconds
(``time_sec``/``time_nsec`` combined), float fields seconds.  When the
default reading would put any point more than 1 h from the header stamp, the
other readings are tried in the order (other mode, same unit), then for floats
(default mode, ns) and (other mode, ns); the first that keeps every point
within 1 h is used.  Nothing plausible → :class:`~pipeslam.errors.InputError`.

Written layout (``point_step`` 24, little-endian, ``height`` 1)::

    offset 0 x float32 | 4 y float32 | 8 z float32 | 12 intensity float32 |
    16 tag uint8 | 17 line uint8 | 18..19 padding |
    20 offset_time uint32 (int32 when a frame has negative offsets), ns after the header stamp
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from pipeslam.errors import InputError
from pipeslam.io.rosmsgs import header, stamp_ns, typestore_for
from pipeslam.types import LidarScan

__all__ = ["decode_pointcloud2", "encode_pointcloud2"]

_DATATYPES = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}
_HOUR_NS = 3_600 * 1_000_000_000
_TIME_FIELDS = (
    ("timestamp", "absolute"),
    ("offset_time", "relative"),
    ("t", "relative"),
    ("time", "relative"),
)


def _dtype(msg: Any, topic: str) -> np.dtype:
    endian = ">" if msg.is_bigendian else "<"
    names, formats, offsets = [], [], []
    for f in msg.fields:
        if f.datatype not in _DATATYPES:
            raise InputError(
                f"{topic}: PointCloud2 field {f.name!r} has unknown datatype {f.datatype}"
            )
        code = _DATATYPES[f.datatype]
        fmt = code if code[1] == "1" else endian + code
        names.append(f.name)
        formats.append((fmt, (f.count,)) if f.count > 1 else fmt)
        offsets.append(f.offset)
    try:
        return np.dtype(
            {"names": names, "formats": formats, "offsets": offsets, "itemsize": msg.point_step}
        )
    except ValueError as err:
        raise InputError(
            f"{topic}: PointCloud2 fields do not fit point_step {msg.point_step} ({err})"
        ) from err


def _column(arr: np.ndarray, name: str) -> np.ndarray:
    col = arr[name]
    return col[:, 0] if col.ndim > 1 else col


def _point_offsets(arr: np.ndarray, t_ns: int, topic: str) -> tuple[NDArray[np.int64], str]:
    names = arr.dtype.names or ()
    if "time_sec" in names and "time_nsec" in names:
        raw: np.ndarray = _column(arr, "time_sec").astype(np.int64) * 1_000_000_000 + _column(
            arr, "time_nsec"
        ).astype(np.int64)
        field, mode = "time_sec/time_nsec", "absolute"
    else:
        found = next(((n, m) for n, m in _TIME_FIELDS if n in names), None)
        if found is None:
            return np.zeros(arr.shape[0], dtype=np.int64), "no per-point time"
        field, mode = found
        raw = _column(arr, field)
    other = "relative" if mode == "absolute" else "absolute"
    is_float = raw.dtype.kind == "f"
    unit = "s" if is_float else "ns"
    readings = [(mode, unit), (other, unit)]
    if is_float:
        readings += [(mode, "ns"), (other, "ns")]
    for rmode, runit in readings:
        if is_float:
            ns = np.rint(raw.astype(np.float64) * (1e9 if runit == "s" else 1.0))
            if raw.size and not (np.abs(ns) < 2.0**62).all():  # NaN or beyond int64
                continue
            values = ns.astype(np.int64)
        else:
            values = raw.astype(np.int64)
        offsets = values - t_ns if rmode == "absolute" else values
        if offsets.size == 0 or np.abs(offsets).max() <= _HOUR_NS:
            return offsets, f"per-point time from {field} ({rmode}, {runit})"
    raise InputError(
        f"{topic}: per-point time field {field!r} is more than 1 h from the header stamp "
        "in every reading (absolute/relative, s/ns)"
    )


def decode_pointcloud2(msg: Any, topic: str = "") -> tuple[LidarScan, str]:
    """Decode a deserialised PointCloud2 into a :class:`LidarScan` and a note on its time field.

    ``points`` (N, 3) float64 in the message's frame (the lidar frame);
    ``reflectivity`` from ``intensity`` or ``reflectivity``; ``tag``; ``line``
    from ``line`` or ``ring``.  Raises :class:`InputError` without x/y/z fields.
    """
    t_ns = stamp_ns(msg.header)
    dtype = _dtype(msg, topic)
    missing = [a for a in "xyz" if a not in (dtype.names or ())]
    if missing:
        raise InputError(
            f"{topic}: PointCloud2 has no {'/'.join(missing)} field (fields: "
            f"{', '.join(dtype.names or ())})"
        )
    data = np.asarray(msg.data, dtype=np.uint8)
    width, height = int(msg.width), int(msg.height)
    row_bytes = width * msg.point_step
    if data.size < (height - 1) * msg.row_step + row_bytes:
        raise InputError(
            f"{topic}: PointCloud2 data holds {data.size} bytes, "
            f"{height}x{width} points of {msg.point_step} need more"
        )
    if height > 1 and msg.row_step != row_bytes:
        rows = np.lib.stride_tricks.as_strided(
            data, shape=(height, row_bytes), strides=(msg.row_step, 1)
        )
        data = np.ascontiguousarray(rows)
    arr = np.frombuffer(data.tobytes()[: height * row_bytes], dtype=dtype)
    xyz = np.stack([_column(arr, a) for a in "xyz"], axis=1).astype(np.float64)
    keep = np.isfinite(xyz).all(axis=1)
    arr = arr[keep]
    offsets, note = _point_offsets(arr, t_ns, topic)
    names = dtype.names or ()

    def pick(*candidates: str, cast: type) -> np.ndarray | None:
        name = next((n for n in candidates if n in names), None)
        return None if name is None else _column(arr, name).astype(cast)

    scan = LidarScan(
        t_ns=t_ns,
        points=xyz[keep],
        point_offset_ns=offsets,
        reflectivity=pick("intensity", "reflectivity", cast=np.float32),
        tag=pick("tag", cast=np.uint8),
        line=pick("line", "ring", "laser_id", cast=np.uint8),
        dropped_nan=int(keep.size - keep.sum()),
    )
    return scan, note


def encode_pointcloud2(scan: LidarScan, ros_version: Literal[1, 2], frame_id: str = "lidar") -> Any:
    """A PointCloud2 message object (of the ROS 1 or 2 typestore) holding ``scan``, layout above."""
    store = typestore_for(ros_version)
    offsets = np.asarray(scan.point_offset_ns, dtype=np.int64)
    n = len(scan)
    signed = bool(n and offsets.min() < 0)
    time_code, time_type = ("<i4", 5) if signed else ("<u4", 6)
    limits = np.iinfo(np.int32 if signed else np.uint32)
    if n and (offsets.min() < limits.min or offsets.max() > limits.max):
        raise InputError(
            f"LiDAR frame at {scan.t_ns} ns: point offsets exceed 32-bit ns for PointCloud2"
        )
    dtype = np.dtype(
        {
            "names": ["x", "y", "z", "intensity", "tag", "line", "offset_time"],
            "formats": ["<f4", "<f4", "<f4", "<f4", "u1", "u1", time_code],
            "offsets": [0, 4, 8, 12, 16, 17, 20],
            "itemsize": 24,
        }
    )
    pts = np.zeros(n, dtype=dtype)
    for i, axis in enumerate("xyz"):
        pts[axis] = scan.points[:, i]
    for name, values in (("intensity", scan.reflectivity), ("tag", scan.tag), ("line", scan.line)):
        if values is not None:
            pts[name] = values
    pts["offset_time"] = offsets
    field_cls = store.types["sensor_msgs/msg/PointField"]
    fields = [
        field_cls(name=name, offset=off, datatype=dt, count=1)
        for name, off, dt in (
            ("x", 0, 7),
            ("y", 4, 7),
            ("z", 8, 7),
            ("intensity", 12, 7),
            ("tag", 16, 2),
            ("line", 17, 2),
            ("offset_time", 20, time_type),
        )
    ]
    return store.types["sensor_msgs/msg/PointCloud2"](
        header=header(store, scan.t_ns, frame_id),
        height=1,
        width=n,
        fields=fields,
        is_bigendian=False,
        point_step=24,
        row_step=24 * n,
        data=np.frombuffer(pts.tobytes(), dtype=np.uint8),
        is_dense=True,
    )
