"""Read the numeric CSV files a run writes (``profile.csv``, ``centerline.csv``) by column name."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipeslam.errors import InputError

__all__ = ["read_csv_columns"]


def read_csv_columns(path: Path) -> dict[str, np.ndarray]:
    """The file's columns by header name: one header line, then numbers (empty cells NaN).

    Raises :class:`~pipeslam.errors.InputError` naming the file when it cannot be
    read or a row's width differs from the header's.
    """
    path = Path(path)
    try:
        with open(path) as fh:
            names = fh.readline().strip().split(",")
        data = np.genfromtxt(path, delimiter=",", skip_header=1, dtype=float, ndmin=2)
    except (OSError, ValueError) as err:
        raise InputError(f"{path}: not a readable CSV ({err})") from err
    if data.size and data.shape[1] != len(names):
        raise InputError(f"{path}: {data.shape[1]} columns, header names {len(names)}")
    data = data.reshape(-1, len(names))
    return {name: data[:, i] for i, name in enumerate(names)}
