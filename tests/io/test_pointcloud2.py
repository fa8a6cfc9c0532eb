"""PointCloud2 decoding: layouts (padding, endianness, organised, float64) and time fields."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from pipeslam.errors import InputError
from pipeslam.io.pointcloud2 import decode_pointcloud2
from pipeslam.io.rosmsgs import header, typestore_for

STORE = typestore_for(2)
CODES = {"i1": 1, "u1": 2, "i2": 3, "u2": 4, "i4": 5, "u4": 6, "f4": 7, "f8": 8}
STAMP = 1_650_000_000_250_000_000


def _cloud(arr: np.ndarray, height: int = 1, row_pad: int = 0, stamp: int = STAMP) -> Any:
    """A PointCloud2 holding ``arr`` (a structured array whose dtype is the wire layout)."""
    dt = arr.dtype
    fields = [
        STORE.types["sensor_msgs/msg/PointField"](
            name=name,
            offset=dt.fields[name][1],
            datatype=CODES[dt.fields[name][0].str[1:]],
            count=1,
        )
        for name in dt.names
    ]
    width = arr.size // height
    rows = arr.reshape(height, width)
    data = b"".join(r.tobytes() + b"\xab" * row_pad for r in rows)
    return STORE.types["sensor_msgs/msg/PointCloud2"](
        header=header(STORE, stamp, "lidar"),
        height=height,
        width=width,
        fields=fields,
        is_bigendian=dt.fields["x"][0].byteorder == ">",
        point_step=dt.itemsize,
        row_step=dt.itemsize * width + row_pad,
        data=np.frombuffer(data, dtype=np.uint8),
        is_dense=False,
    )


def _layout(spec: list[tuple[str, str, int]], itemsize: int) -> np.dtype:
    names, formats, offsets = zip(*spec, strict=True)
    return np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": itemsize})


def _fill(dt: np.dtype, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    arr = np.zeros(n, dtype=dt)
    for axis in "xyz":
        arr[axis] = rng.uniform(-10, 10, n)
    return arr


@pytest.mark.parametrize("endian", ["<", ">"])
def test_padding_and_endianness(endian: str) -> None:
    dt = _layout(
        [
            ("x", f"{endian}f4", 0),
            ("y", f"{endian}f4", 4),
            ("z", f"{endian}f4", 8),
            ("intensity", f"{endian}f4", 16),
            ("ring", f"{endian}u2", 20),
            ("t", f"{endian}u4", 24),
        ],
        itemsize=32,
    )
    arr = _fill(dt, 100, 1)
    arr["intensity"] = np.arange(100)
    arr["ring"] = np.arange(100) % 16
    arr["t"] = np.arange(100) * 1000
    scan, note = decode_pointcloud2(_cloud(arr))
    np.testing.assert_array_equal(scan.points, np.stack([arr[a] for a in "xyz"], 1).astype(float))
    np.testing.assert_array_equal(scan.reflectivity, np.arange(100, dtype=np.float32))
    np.testing.assert_array_equal(scan.line, np.arange(100) % 16)
    np.testing.assert_array_equal(scan.point_offset_ns, np.arange(100) * 1000)
    assert scan.t_ns == STAMP
    assert note == "per-point time from t (relative, ns)"


def test_organised_cloud_with_nans_and_row_padding() -> None:
    dt = _layout(
        [("x", "<f8", 0), ("y", "<f8", 8), ("z", "<f8", 16), ("offset_time", "<u4", 24)], 32
    )
    arr = _fill(dt, 6 * 5, 2)
    arr["offset_time"] = np.arange(30) * 10
    bad = np.array([0, 7, 13, 29])
    arr["y"][bad[:2]] = np.nan
    arr["z"][bad[2:]] = np.inf
    scan, _ = decode_pointcloud2(_cloud(arr, height=6, row_pad=12))
    keep = np.setdiff1d(np.arange(30), bad)
    assert scan.dropped_nan == 4
    np.testing.assert_array_equal(scan.points, np.stack([arr[a][keep] for a in "xyz"], 1))
    np.testing.assert_array_equal(scan.point_offset_ns, keep * 10)


TIME_CASES = [
    # field layout, stored values from offsets (ns) and stamp, expected note
    ("timestamp", "<f8", lambda off, st: (st + off).astype(np.float64), "timestamp (absolute, ns)"),
    ("timestamp", "<f8", lambda off, st: (st + off) * 1e-9, "timestamp (absolute, s)"),
    ("offset_time", "<u4", lambda off, st: off, "offset_time (relative, ns)"),
    ("t", "<u4", lambda off, st: off, "t (relative, ns)"),
    ("time", "<f4", lambda off, st: off * 1e-9, "time (relative, s)"),
    ("time", "<f8", lambda off, st: (st + off) * 1e-9, "time (absolute, s)"),
]


@pytest.mark.parametrize(("name", "fmt", "make", "note"), TIME_CASES)
def test_time_fields(name: str, fmt: str, make: Any, note: str) -> None:
    offsets = np.arange(0, 100_000_000, 1_000_000, dtype=np.int64)  # 0..99 ms
    dt = _layout([("x", "<f4", 0), ("y", "<f4", 4), ("z", "<f4", 8), (name, fmt, 16)], 24)
    arr = _fill(dt, offsets.size, 3)
    arr[name] = make(offsets, STAMP)
    scan, got_note = decode_pointcloud2(_cloud(arr))
    assert got_note == f"per-point time from {note}"
    # float32 seconds and float64 absolute seconds keep ~µs: tolerance by resolution
    tol = 1_000 if "s)" in note else 0
    np.testing.assert_allclose(scan.point_offset_ns, offsets, atol=tol)


def test_time_sec_nsec_and_small_stamps() -> None:
    offsets = np.arange(-80_000_000, 0, 2_000_000, dtype=np.int64)
    dt = _layout(
        [
            ("x", "<f4", 0),
            ("y", "<f4", 4),
            ("z", "<f4", 8),
            ("time_sec", "<u4", 12),
            ("time_nsec", "<u4", 16),
        ],
        20,
    )
    arr = _fill(dt, offsets.size, 4)
    sec, nsec = np.divmod(STAMP + offsets, 1_000_000_000)
    arr["time_sec"], arr["time_nsec"] = sec, nsec
    scan, note = decode_pointcloud2(_cloud(arr))
    assert note == "per-point time from time_sec/time_nsec (absolute, ns)"
    np.testing.assert_array_equal(scan.point_offset_ns, offsets)
    # a simulated clock starting near 0: relative offsets stay relative
    dt2 = _layout(
        [("x", "<f4", 0), ("y", "<f4", 4), ("z", "<f4", 8), ("offset_time", "<u4", 12)], 16
    )
    arr2 = _fill(dt2, 50, 5)
    arr2["offset_time"] = np.arange(50) * 2_000_000
    scan2, _ = decode_pointcloud2(_cloud(arr2, stamp=50_000_000))
    np.testing.assert_array_equal(scan2.point_offset_ns, np.arange(50) * 2_000_000)


def test_missing_xyz_is_an_input_error() -> None:
    dt = _layout([("x", "<f4", 0), ("y", "<f4", 4), ("intensity", "<f4", 8)], 12)
    with pytest.raises(
        InputError, match=r"/cloud: PointCloud2 has no z field \(fields: x, y, intensity\)"
    ):
        decode_pointcloud2(_cloud(np.zeros(3, dtype=dt)), "/cloud")


def test_implausible_time_is_an_input_error() -> None:
    dt = _layout([("x", "<f4", 0), ("y", "<f4", 4), ("z", "<f4", 8), ("timestamp", "<f8", 16)], 24)
    arr = _fill(dt, 4, 6)
    arr["timestamp"] = 1e30
    with pytest.raises(InputError, match="/c: per-point time field 'timestamp' is more than 1 h"):
        decode_pointcloud2(_cloud(arr), "/c")
