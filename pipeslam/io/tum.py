"""TUM trajectory files: ``t x y z qx qy qz qw`` per line, time in seconds.

The format evo and most SLAM tools read.  pipeslam writes the base frame in
the map frame, one line per pose, with nanosecond-exact times (9 decimals).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipeslam.errors import InputError
from pipeslam.geometry import make_transform, matrix_from_quaternion, quaternion_from_matrix
from pipeslam.io.atomic import atomic_write
from pipeslam.types import Trajectory

__all__ = ["read_tum", "write_tum"]


def write_tum(path: Path | str, trajectory: Trajectory) -> Path:
    """Write ``trajectory`` (poses only) as a TUM file, atomically."""
    q = quaternion_from_matrix(trajectory.T_map_base[:, :3, :3]) if len(trajectory) else np.zeros((0, 4))
    xyz = trajectory.positions
    with atomic_write(path) as fh:
        fh.write("# t x y z qx qy qz qw  (base frame in map frame; t in s)\n")
        for t_ns, p, qi in zip(trajectory.t_ns, xyz, q, strict=True):
            sec, nsec = divmod(int(t_ns), 1_000_000_000)
            fh.write(
                f"{sec}.{nsec:09d} {p[0]:.6f} {p[1]:.6f} {p[2]:.6f} "
                f"{qi[0]:.9f} {qi[1]:.9f} {qi[2]:.9f} {qi[3]:.9f}\n"
            )
    return Path(path)


def read_tum(path: Path | str) -> Trajectory:
    """Read a TUM file written by pipeslam or any other tool."""
    path = Path(path)
    times: list[int] = []
    rows: list[list[float]] = []
    try:
        lines = path.read_text().splitlines()
    except OSError as err:
        raise InputError(f"{path}: cannot read trajectory ({err.strerror or err})") from err
    for lineno, line in enumerate(lines, start=1):
        text = line.strip()
        if not text or text.startswith("#"):
            continue
        parts = text.replace(",", " ").split()
        if len(parts) != 8:
            raise InputError(f"{path}:{lineno}: expected 8 columns 't x y z qx qy qz qw', got {len(parts)}")
        try:
            values = [float(v) for v in parts[1:]]
            sec, _, frac = parts[0].partition(".")
            t_ns = int(sec) * 1_000_000_000 + int((frac + "000000000")[:9]) if frac else int(float(parts[0]) * 1e9)
        except ValueError as err:
            raise InputError(f"{path}:{lineno}: not a number ({err})") from err
        times.append(t_ns)
        rows.append(values)
    data = np.asarray(rows, dtype=float).reshape(-1, 7)
    t = np.asarray(times, dtype=np.int64)
    if np.any(np.diff(t) <= 0):
        raise InputError(f"{path}: time stamps are not strictly increasing")
    R = matrix_from_quaternion(data[:, 3:7]) if len(data) else np.zeros((0, 3, 3))
    return Trajectory(t_ns=t, T_map_base=make_transform(R, data[:, :3]))
