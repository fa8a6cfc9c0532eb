"""Reading point clouds from PLY, PCD, LAS/LAZ and XYZ/CSV/TXT files.

Every reader returns float64 coordinates ``(N, 3)`` in the file's own frame
(metres, as stored) and a dict of per-point attributes (arrays with ``N``
rows).  Points with a NaN or infinite coordinate are dropped (organised
stereo clouds mark missing pixels that way) and the count is logged.
"""

from __future__ import annotations

import logging
import re
from pathlib import Path
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from pipeslam.errors import InputError

__all__ = ["CLOUD_SUFFIXES", "Cloud", "load_cloud", "read_cloud"]

_log = logging.getLogger(__name__)

CLOUD_SUFFIXES = (".ply", ".pcd", ".las", ".laz", ".xyz", ".csv", ".txt")
_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$|^[+-]?(nan|inf)$", re.IGNORECASE)


class Cloud(NamedTuple):
    """A cloud as read: ``points`` (N, 3) float64, per-point ``attributes``, ``n_dropped``."""

    points: NDArray[np.float64]
    attributes: dict[str, NDArray[np.generic]]
    n_dropped: int


def read_cloud(path: Path | str) -> tuple[NDArray[np.float64], dict[str, NDArray[np.generic]]]:
    """Read a cloud file: ``(points (N, 3) float64, attributes)``; see :func:`load_cloud`."""
    cloud = load_cloud(path)
    return cloud.points, cloud.attributes


def load_cloud(path: Path | str) -> Cloud:
    """Read a PLY, PCD (ascii, binary, binary_compressed), LAS/LAZ or XYZ/CSV/TXT cloud.

    Text files hold one point per line, comma- or whitespace-separated; ``#``
    lines are comments; a first line of column names is allowed (then the
    columns named ``x``, ``y``, ``z`` are the coordinates, otherwise the first
    three).  Non-finite points are dropped.

    Raises
    ------
    InputError
        Missing file, unknown extension, unreadable content or no finite point;
        the message names the file.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in CLOUD_SUFFIXES:
        raise InputError(
            f"{path}: unknown cloud extension {path.suffix!r} (expected one of {', '.join(CLOUD_SUFFIXES)})"
        )
    if not path.is_file():
        raise InputError(f"{path}: no such cloud file")
    if suffix in (".ply", ".pcd"):
        points, attributes = _read_open3d(path)
    elif suffix in (".las", ".laz"):
        points, attributes = _read_las(path)
    else:
        points, attributes = _read_text(path)
    finite = np.all(np.isfinite(points), axis=1)
    n_dropped = int(len(points) - np.count_nonzero(finite))
    if n_dropped:
        _log.info(
            "%s: dropped %d of %d points with NaN/inf coordinates", path, n_dropped, len(points)
        )
        points = points[finite]
        attributes = {k: v[finite] for k, v in attributes.items()}
    if len(points) == 0:
        raise InputError(f"{path}: the cloud holds no finite point")
    return Cloud(points, attributes, n_dropped)


def _read_open3d(path: Path) -> tuple[NDArray[np.float64], dict[str, NDArray[np.generic]]]:
    import open3d as o3d

    try:
        cloud = o3d.t.io.read_point_cloud(
            path, remove_nan_points=False, remove_infinite_points=False
        )
    except RuntimeError as err:
        raise InputError(f"{path}: cannot read the cloud ({err})") from err
    if "positions" not in cloud.point:
        raise InputError(f"{path}: the cloud holds no point (or is not a valid {path.suffix} file)")
    points = cloud.point["positions"].numpy().astype(np.float64)
    attributes: dict[str, NDArray[np.generic]] = {}
    for key in cloud.point:
        if key != "positions":
            values = cloud.point[key].numpy()
            attributes[key] = values[:, 0] if values.ndim == 2 and values.shape[1] == 1 else values
    return points, attributes


def _read_las(path: Path) -> tuple[NDArray[np.float64], dict[str, NDArray[np.generic]]]:
    import laspy

    try:
        las = laspy.read(path)
    except (laspy.errors.LaspyException, OSError, ValueError) as err:
        raise InputError(f"{path}: cannot read the LAS/LAZ cloud ({err})") from err
    points = np.column_stack([np.asarray(las.x), np.asarray(las.y), np.asarray(las.z)]).astype(
        np.float64
    )
    skip = {"X", "Y", "Z"}
    attributes = {
        name: np.asarray(las[name]) for name in las.point_format.dimension_names if name not in skip
    }
    return points, attributes


def _read_text(path: Path) -> tuple[NDArray[np.float64], dict[str, NDArray[np.generic]]]:
    try:
        with path.open() as fh:
            lines = [line for line in fh if line.strip() and not line.lstrip().startswith("#")]
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"{path}: cannot read the text cloud ({err})") from err
    if not lines:
        raise InputError(f"{path}: the cloud holds no point")
    delimiter = "," if "," in lines[-1] else None
    first = [t.strip() for t in lines[0].split(delimiter)]
    names = None
    if not all(_NUMBER.match(t) for t in first):
        names = [t.lower() for t in first]
        lines = lines[1:]
    try:
        table = np.loadtxt(lines, delimiter=delimiter, ndmin=2, dtype=np.float64)
    except ValueError as err:
        raise InputError(f"{path}: not a table of numbers ({err})") from err
    if table.shape[1] < 3 or len(table) == 0:
        raise InputError(f"{path}: expected at least 3 numeric columns, got shape {table.shape}")
    if names is not None and len(names) != table.shape[1]:
        raise InputError(f"{path}: {len(names)} column names for {table.shape[1]} columns")
    if names is not None and {"x", "y", "z"} <= set(names):
        xyz = [names.index(c) for c in ("x", "y", "z")]
    else:
        xyz = [0, 1, 2]
    names = names or ["x", "y", "z"] + [f"column_{i}" for i in range(3, table.shape[1])]
    attributes: dict[str, NDArray[np.generic]] = {
        names[i]: table[:, i] for i in range(table.shape[1]) if i not in xyz
    }
    return table[:, xyz], attributes
