"""The fused map as a coloured point cloud: PLY (always), PCD and LAS (on request).

Every file carries the map-frame coordinates (m), the per-point radial
``deviation_m`` (+ into the pipe) and an 8-bit RGB colour.  Colours:

- a matplotlib colour map (``report.colormap``, perceptual ``cividis`` by
  default) over deviation −r … +r with r = ``report.deviation_range_m``;
- ``"thesis"``: the scheme of the thesis' deviation plots — green within
  ±r/2 of the wall, blue further outward, yellow r/2 … r inward, red more than
  r inward, black where the deviation is unknown.

All files are written atomically.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import laspy
import matplotlib
import numpy as np
from numpy.typing import NDArray

from pipeslam.errors import ConfigError
from pipeslam.io.atomic import atomic_path, atomic_write

__all__ = ["deviation_colors", "write_las", "write_pcd", "write_ply"]

FloatArray = NDArray[np.floating[Any]]
ByteArray = NDArray[np.uint8]

_CHUNK = 1 << 20  # points converted and written at a time (a 1 km map holds ~2e7)

_THESIS = {"green": (0, 170, 0), "blue": (0, 70, 255), "yellow": (255, 215, 0), "red": (220, 0, 0)}


def deviation_colors(deviation_m: FloatArray, colormap: str, range_m: float) -> ByteArray:
    """RGB (N, 3) uint8 for deviations (N,) (see module docstring); raises ConfigError for an unknown map."""
    dev = np.asarray(deviation_m, dtype=float)
    if colormap == "thesis":
        rgb = np.zeros((len(dev), 3), dtype=np.uint8)
        finite = np.isfinite(dev)
        d = np.where(finite, dev, 0.0)
        rgb[finite & (np.abs(d) <= range_m / 2)] = _THESIS["green"]
        rgb[finite & (d < -range_m / 2)] = _THESIS["blue"]
        rgb[finite & (d > range_m / 2) & (d <= range_m)] = _THESIS["yellow"]
        rgb[finite & (d > range_m)] = _THESIS["red"]
        return rgb
    try:
        cmap = matplotlib.colormaps[colormap]
    except KeyError as err:
        raise ConfigError(f"report.colormap: unknown colour map {colormap!r}") from err
    rgb = np.empty((len(dev), 3), dtype=np.uint8)
    for lo in range(0, len(dev), _CHUNK):  # cmap returns (n, 4) float64: bounded by chunks
        u = np.clip((np.nan_to_num(dev[lo : lo + _CHUNK]) + range_m) / (2 * range_m), 0.0, 1.0)
        rgb[lo : lo + _CHUNK] = (cmap(u)[:, :3] * 255 + 0.5).astype(np.uint8)
    return rgb


def _records(points_map: FloatArray, deviation_m: FloatArray, rgb: ByteArray) -> np.ndarray:
    dtype = [
        ("x", "<f8"),
        ("y", "<f8"),
        ("z", "<f8"),
        ("deviation_m", "<f4"),
        ("red", "u1"),
        ("green", "u1"),
        ("blue", "u1"),
    ]
    rec = np.empty(len(points_map), dtype=dtype)
    rec["x"], rec["y"], rec["z"] = points_map[:, 0], points_map[:, 1], points_map[:, 2]
    rec["deviation_m"] = deviation_m
    rec["red"], rec["green"], rec["blue"] = rgb[:, 0], rgb[:, 1], rgb[:, 2]
    return rec


def write_ply(path: Path, points_map: FloatArray, deviation_m: FloatArray, rgb: ByteArray) -> Path:
    """Binary little-endian PLY with x, y, z (double), deviation_m (float) and red, green, blue (uchar).

    Written in chunks of ``_CHUNK`` points, so the file's records never exist in memory at once.
    """
    header = (
        "ply\nformat binary_little_endian 1.0\ncomment pipeslam map, map frame, deviation_m + into the pipe\n"
        f"element vertex {len(points_map)}\nproperty double x\nproperty double y\nproperty double z\n"
        "property float deviation_m\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n"
    )
    with atomic_write(path, "wb") as fh:
        fh.write(header.encode("ascii"))
        for lo in range(0, len(points_map), _CHUNK):
            hi = lo + _CHUNK
            fh.write(_records(points_map[lo:hi], deviation_m[lo:hi], rgb[lo:hi]).tobytes())
    return Path(path)


def write_pcd(path: Path, points_map: FloatArray, deviation_m: FloatArray, rgb: ByteArray) -> Path:
    """Binary PCD v0.7: x y z (F4 — what PCD readers such as Open3D accept), deviation_m (F4),
    rgb packed 0x00RRGGBB (U4)."""
    packed = (rgb[:, 0].astype(np.uint32) << 16) | (rgb[:, 1].astype(np.uint32) << 8) | rgb[:, 2]
    rec = np.empty(
        len(points_map),
        dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("d", "<f4"), ("rgb", "<u4")],
    )
    rec["x"], rec["y"], rec["z"] = points_map.T
    rec["d"], rec["rgb"] = deviation_m, packed
    header = (
        "# .PCD v0.7 - pipeslam map\nVERSION 0.7\nFIELDS x y z deviation_m rgb\nSIZE 4 4 4 4 4\n"
        f"TYPE F F F F U\nCOUNT 1 1 1 1 1\nWIDTH {len(rec)}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\n"
        f"POINTS {len(rec)}\nDATA binary\n"
    )
    with atomic_write(path, "wb") as fh:
        fh.write(header.encode("ascii"))
        fh.write(rec.tobytes())
    return Path(path)


def write_las(path: Path, points_map: FloatArray, deviation_m: FloatArray, rgb: ByteArray) -> Path:
    """LAS 1.4 (point format 7, 0.1 mm scale) with an extra ``deviation_m`` dimension."""
    header = laspy.LasHeader(point_format=7, version="1.4")
    header.offsets = points_map.min(axis=0) if len(points_map) else np.zeros(3)
    header.scales = np.full(3, 1e-4)
    header.add_extra_dim(laspy.ExtraBytesParams(name="deviation_m", type=np.float32))
    las = laspy.LasData(header)
    las.x, las.y, las.z = points_map[:, 0], points_map[:, 1], points_map[:, 2]
    las.red, las.green, las.blue = (rgb.astype(np.uint16) * 257).T
    las.deviation_m = deviation_m.astype(np.float32)
    with atomic_path(path) as tmp:
        las.write(str(tmp))
    return Path(path)
