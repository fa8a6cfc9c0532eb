"""The CSV log folder of structured-light rigs: ``ring.csv``, ``encoder.csv``, ``imu.csv``.

- ``ring.csv``: ``t, r_0 .. r_{N-1}``: image radii (px) at N equally spaced image
  angles ``2π·i/N`` from 0; NaN, inf, 0 or the sentinel mean "no laser seen".
- ``encoder.csv``: ``t, ticks``; distance = (ticks − first ticks) / ``ticks_per_m``.
- ``imu.csv``: ``t, roll_deg, pitch_deg, yaw_deg`` with R = Rz(yaw)·Ry(pitch)·Rx(roll)
  (IMU frame in a gravity-aligned world frame); no rates.

``t`` is seconds (parsed to exact integer nanoseconds when written as a plain
decimal).  Lines starting with ``#`` are comments; a first line whose first
column is not a number is a header of column names.  Files are read line by
line (memory independent of their length); a row with the wrong number of
columns or a non-number is an :class:`~pipeslam.errors.InputError` naming
``file:line``.
"""

from __future__ import annotations

import itertools
import math
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO

import numpy as np

from pipeslam.errors import InputError
from pipeslam.geometry import (
    matrix_from_quaternion,
    matrix_from_rpy,
    quaternion_from_matrix,
    rpy_from_matrix,
)
from pipeslam.types import EncoderSample, ImuSample, RingFrame

__all__ = [
    "LOG_COLUMNS",
    "LOG_FILES",
    "LogSummary",
    "format_time",
    "parse_time_ns",
    "read_encoder_csv",
    "read_imu_csv",
    "read_ring_csv",
    "ring_angles",
    "scan_log",
    "write_encoder_row",
    "write_imu_row",
    "write_ring_row",
]

LOG_FILES = ("ring.csv", "encoder.csv", "imu.csv")
LOG_COLUMNS: dict[str, int | None] = {"ring.csv": None, "encoder.csv": 2, "imu.csv": 4}
"""Columns per row of each log file (None: whatever the first row has)."""
_DECIMAL = re.compile(r"(-?)(\d+)(?:\.(\d*))?")


def parse_time_ns(text: str) -> int:
    """Seconds as text → integer ns, exact for plain decimals (``"12.000000001"``)."""
    text = text.strip()
    m = _DECIMAL.fullmatch(text)
    if m is None:
        return round(float(text) * 1e9)
    sign, whole, frac = m.groups()
    ns = int(whole) * 1_000_000_000 + int((frac or "").ljust(9, "0")[:9] or 0)
    return -ns if sign else ns


def format_time(t_ns: int) -> str:
    """Integer ns → seconds with 9 decimals (exact)."""
    sign = "-" if t_ns < 0 else ""
    sec, nsec = divmod(abs(int(t_ns)), 1_000_000_000)
    return f"{sign}{sec}.{nsec:09d}"


def ring_angles(n: int) -> np.ndarray:
    """The N image angles of a ring log, ``2π·i/N`` (rad)."""
    return np.arange(n) * (2.0 * math.pi / n) if n else np.zeros(0)


@dataclass(frozen=True, slots=True)
class LogSummary:
    """What one pass of :func:`scan_log` finds: data rows, first/last time, columns per row."""

    count: int
    start_ns: int | None
    end_ns: int | None
    columns: int | None


def _lines(path: Path, columns: int | None) -> Iterator[tuple[int, list[str]]]:
    """(line number, cells) per data row: comments and a header skipped, column counts checked."""
    try:
        fh = path.open()
    except OSError as err:
        raise InputError(f"{path}: cannot read ({err.strerror or err})") from err
    with fh:
        first = True
        for lineno, line in enumerate(fh, start=1):
            text = line.strip()
            if not text or text.startswith("#"):
                continue
            cells = text.split(",")
            if first:
                first = False
                try:
                    float(cells[0])
                except ValueError:
                    if columns is not None and len(cells) != columns:
                        raise InputError(
                            f"{path}:{lineno}: header has {len(cells)} columns, expected {columns}"
                        ) from None
                    columns = len(cells)
                    continue
            if columns is None:
                columns = len(cells)
            if len(cells) != columns:
                raise InputError(f"{path}:{lineno}: {len(cells)} columns, expected {columns}")
            yield lineno, cells


def _time(path: Path, lineno: int, cell: str) -> int:
    try:
        return parse_time_ns(cell)
    except ValueError as err:
        raise InputError(f"{path}:{lineno}: time is not a number ({cell.strip()!r})") from err


def scan_log(path: Path, columns: int | None) -> LogSummary:
    """Count the data rows of a log file and read its first and last time, checking column counts.

    Cheap (cells are split, not parsed); the values are checked when read.
    """
    count, first, last, found = 0, None, None, columns
    for lineno, cells in _lines(path, columns):
        if first is None:
            first = _time(path, lineno, cells[0])
        last, found = (lineno, cells[0]), len(cells)
        count += 1
    end = _time(path, last[0], last[1]) if last is not None else None
    return LogSummary(count, first, end, found)


def _rows(path: Path, columns: int | None) -> Iterator[tuple[int, np.ndarray]]:
    """(t_ns, float64 values after the time) per data row."""
    for lineno, cells in _lines(path, columns):
        try:
            values = np.array(cells[1:], dtype=np.float64)
        except ValueError as err:
            raise InputError(f"{path}:{lineno}: not a number ({err})") from err
        yield _time(path, lineno, cells[0]), values


def read_ring_csv(path: Path, invalid_value: float) -> Iterator[RingFrame]:
    """Ring frames of ``ring.csv``; "no laser" values become NaN."""
    angles: np.ndarray | None = None
    for t, r in _rows(path, LOG_COLUMNS["ring.csv"]):
        if angles is None:
            if r.size == 0:
                raise InputError(f"{path}: rows hold a time but no radii")
            angles = ring_angles(r.size)
        bad = ~np.isfinite(r) | (r == 0.0) | (r == invalid_value)
        yield RingFrame(t_ns=t, radii_px=np.where(bad, np.nan, r), angles_rad=angles)


def read_encoder_csv(path: Path, ticks_per_m: float) -> Iterator[EncoderSample]:
    """Encoder samples of ``encoder.csv``: distance from the first row's ticks."""
    first: float | None = None
    for t, (ticks,) in _rows(path, LOG_COLUMNS["encoder.csv"]):
        first = ticks if first is None else first
        yield EncoderSample(t_ns=t, distance_m=(ticks - first) / ticks_per_m)


_IMU_BLOCK = 1024  # imu.csv rows converted to quaternions at once


def read_imu_csv(path: Path) -> Iterator[ImuSample]:
    """Orientation-only IMU samples of ``imu.csv`` (degrees → Hamilton quaternion).

    Rows are converted ``_IMU_BLOCK`` at a time (one rotation conversion per
    block instead of per row); the samples still come one by one.
    """
    rows = _rows(path, LOG_COLUMNS["imu.csv"])
    while block := list(itertools.islice(rows, _IMU_BLOCK)):
        rpy_deg = np.array([values for _, values in block])
        quats = quaternion_from_matrix(matrix_from_rpy(np.radians(rpy_deg)))
        for (t, _), q in zip(block, quats, strict=True):
            yield ImuSample(
                t_ns=t, orientation_xyzw=q, angular_velocity=None, linear_acceleration=None
            )


def write_ring_row(fh: IO[str], frame: RingFrame, invalid_value: float, header: bool) -> None:
    """One ``ring.csv`` row (and the header line first when ``header``); NaN → sentinel.

    Radii are written with 4 decimals (1e-4 px, far below any ring detector's noise).
    """
    n = frame.radii_px.shape[0]
    if header:
        fh.write("t," + ",".join(f"r_{i}" for i in range(n)) + "\n")
    r = np.where(np.isfinite(frame.radii_px), frame.radii_px, invalid_value)
    fh.write(format_time(frame.t_ns) + "," + ",".join(["%.4f"] * n) % tuple(r.tolist()) + "\n")


def write_encoder_row(fh: IO[str], sample: EncoderSample, ticks_per_m: float, header: bool) -> None:
    """One ``encoder.csv`` row: ticks = round(distance · ticks_per_m)."""
    if header:
        fh.write("t,ticks\n")
    fh.write(f"{format_time(sample.t_ns)},{round(sample.distance_m * ticks_per_m)}\n")


def write_imu_row(fh: IO[str], sample: ImuSample, header: bool) -> None:
    """One ``imu.csv`` row of roll, pitch, yaw in degrees (orientation required)."""
    if sample.orientation_xyzw is None:
        raise InputError(f"imu.csv: IMU sample at {sample.t_ns} ns has no orientation to log")
    if header:
        fh.write("t,roll_deg,pitch_deg,yaw_deg\n")
    rpy = np.degrees(rpy_from_matrix(matrix_from_quaternion(sample.orientation_xyzw)))
    fh.write(format_time(sample.t_ns) + "," + ",".join(repr(float(v)) for v in rpy) + "\n")
