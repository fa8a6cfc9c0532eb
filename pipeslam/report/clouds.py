"""The fused map as a coloured point cloud: PLY (always), PCD and LAS (on request).

Every file carries the map-frame coordinates (m), the per-point radial
``deviation_m`` (+ into the pipe) and an 8-bit RGB colour.  Colours:

- a matplotlib colour map (``report.colormap``, perceptual ``cividis`` by
  default) over deviation −r … +r with r = ``report.deviation_range_m``;
- ``"thesis"``: the scheme of the thesis' deviation plots — green within
  ±r/2 of the wall, blue further outward, yellow r/2 … r inward, red more than
  r inward, black where the deviation is unknown.

The writers stream: ``_CHUNK`` points at a time are converted, coloured (when
given a :class:`Colouring` instead of an RGB array) and written, so no
per-point record, colour or float64 copy of the whole map is ever held.
Precision kept in the files: PLY x, y, z float64 (as in memory); PCD x, y, z
float32 (what PCD readers such as Open3D accept: 6e-5 m steps at 1 km from
the origin); LAS x, y, z int32 at 0.1 mm from the cloud's minimum; the
deviation float32 everywhere (7 significant digits); colour 8 bits a channel
(16 in LAS, ×257).  All files are written atomically.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import laspy
import matplotlib
import numpy as np
from numpy.typing import NDArray

from pipeslam.errors import ConfigError
from pipeslam.io.atomic import atomic_path, atomic_write

__all__ = ["Colouring", "colouring", "deviation_colors", "write_las", "write_pcd", "write_ply"]

FloatArray = NDArray[np.floating[Any]]
ByteArray = NDArray[np.uint8]
Colouring = Callable[[FloatArray], ByteArray]
"""Deviations (n,) m → RGB (n, 3) uint8; applied chunk by chunk by the writers."""

_CHUNK = 1 << 20  # points converted and written at a time (a 1 km map holds ~2e7)

_THESIS = {"green": (0, 170, 0), "blue": (0, 70, 255), "yellow": (255, 215, 0), "red": (220, 0, 0)}


def colouring(colormap: str, range_m: float) -> Colouring:
    """The colour function of ``colormap`` over ±``range_m`` (module docstring); ConfigError if unknown."""
    if colormap == "thesis":
        return lambda dev: _thesis(np.asarray(dev, dtype=float), range_m)
    try:
        cmap = matplotlib.colormaps[colormap]
    except KeyError as err:
        raise ConfigError(f"report.colormap: unknown colour map {colormap!r}") from err

    def colour(dev: FloatArray) -> ByteArray:
        u = np.clip(
            (np.nan_to_num(np.asarray(dev, dtype=float)) + range_m) / (2 * range_m), 0.0, 1.0
        )
        return (cmap(u)[:, :3] * 255 + 0.5).astype(np.uint8)

    return colour


def _thesis(dev: NDArray[np.float64], range_m: float) -> ByteArray:
    rgb = np.zeros((len(dev), 3), dtype=np.uint8)
    finite = np.isfinite(dev)
    d = np.where(finite, dev, 0.0)
    rgb[finite & (np.abs(d) <= range_m / 2)] = _THESIS["green"]
    rgb[finite & (d < -range_m / 2)] = _THESIS["blue"]
    rgb[finite & (d > range_m / 2) & (d <= range_m)] = _THESIS["yellow"]
    rgb[finite & (d > range_m)] = _THESIS["red"]
    return rgb


def deviation_colors(deviation_m: FloatArray, colormap: str, range_m: float) -> ByteArray:
    """RGB (N, 3) uint8 for deviations (N,) (see module docstring); raises ConfigError for an unknown map."""
    colour = colouring(colormap, range_m)
    rgb = np.empty((len(deviation_m), 3), dtype=np.uint8)
    for lo in range(0, len(deviation_m), _CHUNK):  # cmap returns (n, 4) float64: bounded by chunks
        rgb[lo : lo + _CHUNK] = colour(deviation_m[lo : lo + _CHUNK])
    return rgb


def _colours(rgb: ByteArray | Colouring, deviation_m: FloatArray, lo: int, hi: int) -> ByteArray:
    """Rows [lo, hi) of the colours: sliced from an array, or computed from those deviations."""
    return rgb(deviation_m[lo:hi]) if callable(rgb) else rgb[lo:hi]


def write_ply(
    path: Path, points_map: FloatArray, deviation_m: FloatArray, rgb: ByteArray | Colouring
) -> Path:
    """Binary little-endian PLY with x, y, z (double), deviation_m (float) and red, green, blue (uchar).

    ``rgb`` is (N, 3) uint8 or a :class:`Colouring` applied per chunk; the
    file is written ``_CHUNK`` points at a time.
    """
    header = (
        "ply\nformat binary_little_endian 1.0\ncomment pipeslam map, map frame, deviation_m + into the pipe\n"
        f"element vertex {len(points_map)}\nproperty double x\nproperty double y\nproperty double z\n"
        "property float deviation_m\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n"
    )
    dtype = [("xyz", "<f8", (3,)), ("deviation_m", "<f4"), ("rgb", "u1", (3,))]
    with atomic_write(path, "wb") as fh:
        fh.write(header.encode("ascii"))
        for lo in range(0, len(points_map), _CHUNK):
            hi = min(lo + _CHUNK, len(points_map))
            rec = np.empty(hi - lo, dtype=dtype)
            rec["xyz"], rec["deviation_m"] = points_map[lo:hi], deviation_m[lo:hi]
            rec["rgb"] = _colours(rgb, deviation_m, lo, hi)
            fh.write(rec.data)
    return Path(path)


def write_pcd(
    path: Path, points_map: FloatArray, deviation_m: FloatArray, rgb: ByteArray | Colouring
) -> Path:
    """Binary PCD v0.7: x y z (F4 — what PCD readers such as Open3D accept), deviation_m (F4),
    rgb packed 0x00RRGGBB (U4); written ``_CHUNK`` points at a time."""
    n = len(points_map)
    header = (
        "# .PCD v0.7 - pipeslam map\nVERSION 0.7\nFIELDS x y z deviation_m rgb\nSIZE 4 4 4 4 4\n"
        f"TYPE F F F F U\nCOUNT 1 1 1 1 1\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\n"
        f"POINTS {n}\nDATA binary\n"
    )
    dtype = [("xyz", "<f4", (3,)), ("d", "<f4"), ("rgb", "<u4")]
    with atomic_write(path, "wb") as fh:
        fh.write(header.encode("ascii"))
        for lo in range(0, n, _CHUNK):
            hi = min(lo + _CHUNK, n)
            c = _colours(rgb, deviation_m, lo, hi).astype(np.uint32)
            rec = np.empty(hi - lo, dtype=dtype)
            rec["xyz"], rec["d"] = points_map[lo:hi], deviation_m[lo:hi]
            rec["rgb"] = (c[:, 0] << 16) | (c[:, 1] << 8) | c[:, 2]
            fh.write(rec.data)
    return Path(path)


def write_las(
    path: Path, points_map: FloatArray, deviation_m: FloatArray, rgb: ByteArray | Colouring
) -> Path:
    """LAS 1.4 (point format 7, 0.1 mm scale) with an extra ``deviation_m`` dimension, in chunks."""
    header = laspy.LasHeader(point_format=7, version="1.4")
    header.offsets = points_map.min(axis=0) if len(points_map) else np.zeros(3)
    header.scales = np.full(3, 1e-4)
    header.add_extra_dim(laspy.ExtraBytesParams(name="deviation_m", type=np.float32))
    with atomic_path(path) as tmp, laspy.open(str(tmp), mode="w", header=header) as writer:
        for lo in range(0, len(points_map), _CHUNK):
            hi = min(lo + _CHUNK, len(points_map))
            rec = laspy.ScaleAwarePointRecord.zeros(hi - lo, header=header)
            rec.x, rec.y, rec.z = points_map[lo:hi, 0], points_map[lo:hi, 1], points_map[lo:hi, 2]
            rec.red, rec.green, rec.blue = (
                _colours(rgb, deviation_m, lo, hi).astype(np.uint16) * 257
            ).T
            rec.deviation_m = np.asarray(deviation_m[lo:hi], dtype=np.float32)
            writer.write_points(rec)
    return Path(path)
