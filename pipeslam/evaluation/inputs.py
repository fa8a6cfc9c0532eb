"""Reading a run folder and a truth folder for evaluation, with checks that name the file.

Run folder (``pipeslam run --out DIR``): ``trajectory.tum``, ``report.json``
and optionally ``covariance.npz`` (``t`` (N,) seconds, ``cov`` (N, 6, 6),
tangent ``[rx ry rz tx ty tz]``).  Truth folder (``pipeslam simulate``):
``truth.tum`` and ``truth.json`` (schema in docs/architecture.md).
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from pipeslam.errors import InputError
from pipeslam.io.csv_columns import read_csv_columns
from pipeslam.io.tum import read_tum
from pipeslam.types import Trajectory

__all__ = ["read_covariances", "read_json", "read_profile", "read_run", "read_truth"]

COVARIANCE_STAMP_TOL_NS = 1_000_000
_ITEM_FIELDS = {
    "anomalies": ("chainage_m",),
    "segments": ("start_m", "end_m"),
    "pieces": ("start_m", "end_m", "diameter_m"),
}
#: fields that must be numbers where present but may be null (a segment no fit could measure)
_NULLABLE_FIELDS = {"segments": ("diameter_m",)}
_KINDS: dict[str, tuple[type, ...]] = {
    "a number": (int, float),
    "a list": (list,),
    "an object": (dict,),
}


def _require(path: Path) -> Path:
    if not path.is_file():
        raise InputError(f"{path}: file not found")
    return path


def read_json(
    path: Path, required: dict[str, str], optional: dict[str, str] | None = None
) -> dict[str, Any]:
    """Load a JSON object; each ``required`` key (and each ``optional`` key that is
    present and not null) must hold "a number", "a list" or "an object"."""
    try:
        data = json.loads(_require(path).read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise InputError(f"{path}: not readable JSON ({err})") from err
    if not isinstance(data, dict):
        raise InputError(f"{path}: expected a JSON object, got {type(data).__name__}")
    present = {k: v for k, v in (optional or {}).items() if data.get(k) is not None}
    for key, kind in {**required, **present}.items():
        value = data.get(key)
        if not isinstance(value, _KINDS[kind]) or isinstance(value, bool):
            raise InputError(f"{path}: key '{key}' missing or not {kind}")
    for key, fields in _ITEM_FIELDS.items():
        items = data.get(key) or []
        if not isinstance(items, list):
            raise InputError(f"{path}: key '{key}' is not a list")
        for i, item in enumerate(items):
            nullable = _NULLABLE_FIELDS.get(key, ())
            if (
                not isinstance(item, dict)
                or "kind" not in item
                or not all(_is_number(item.get(f)) for f in fields)
                or not all(item.get(f) is None or _is_number(item.get(f)) for f in nullable)
            ):
                wanted = ", ".join([*fields, *(f"{f} (or null)" for f in nullable)])
                raise InputError(f"{path}: {key}[{i}] needs numbers {wanted} and a 'kind'")
    return data


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def read_covariances(path: Path, trajectory: Trajectory) -> Trajectory | None:
    """The poses of ``trajectory`` that have a covariance in ``path``, with those covariances.

    None when every entry is NaN: the method (a baseline) reports no covariance.

    Each ``t`` of the file is paired with the trajectory stamp nearest to it
    (within 1 ms); stamps of the file without a pose are an error.
    """
    try:
        with np.load(path) as npz:
            if "t" not in npz or "cov" not in npz:
                raise InputError(f"{path}: needs arrays 't' and 'cov', has {sorted(npz.files)}")
            t, cov = np.asarray(npz["t"], dtype=float), np.asarray(npz["cov"], dtype=float)
    except (OSError, ValueError, zipfile.BadZipFile) as err:
        raise InputError(f"{path}: not a readable .npz ({err})") from err
    if t.ndim != 1 or cov.shape != (t.shape[0], 6, 6):
        raise InputError(
            f"{path}: expected t (N,) and cov (N, 6, 6), got t {t.shape} and cov {cov.shape}"
        )
    if t.shape[0] == 0 or len(trajectory) == 0:
        raise InputError(f"{path}: no covariances or no poses to attach them to")
    if not np.isfinite(cov).any():  # the writer's mark for a method without covariances
        return None
    t_ns = np.round(t * 1e9).astype(np.int64)
    stamps = trajectory.t_ns
    hi = np.clip(np.searchsorted(stamps, t_ns), 0, len(stamps) - 1)
    lo = np.clip(hi - 1, 0, len(stamps) - 1)
    idx = np.where(np.abs(stamps[lo] - t_ns) <= np.abs(stamps[hi] - t_ns), lo, hi)
    orphan = (np.abs(stamps[idx] - t_ns) > COVARIANCE_STAMP_TOL_NS) | np.r_[
        False, np.diff(idx) <= 0
    ]
    if np.any(orphan):
        bad = int(np.argmax(orphan))
        raise InputError(
            f"{path}: t[{bad}] = {t[bad]:.6f} s has no pose of its own in trajectory.tum"
        )
    return Trajectory(
        t_ns=trajectory.t_ns[idx], T_map_base=trajectory.T_map_base[idx], covariance=cov
    )


def read_run(run_dir: Path) -> tuple[Trajectory, Trajectory | None, dict[str, Any]]:
    """Estimated poses, the poses with covariances (None without them), report.json."""
    run_dir = Path(run_dir)
    est = read_tum(_require(run_dir / "trajectory.tum"))
    report = read_json(
        run_dir / "report.json",
        {},
        {"diameter": "an object", "anomalies": "a list", "segments": "a list"},
    )
    value = (report.get("diameter") or {}).get("value_m")
    if value is not None and not _is_number(value):
        raise InputError(f"{run_dir / 'report.json'}: key 'diameter.value_m' is not a number")
    cov_path = run_dir / "covariance.npz"
    with_cov = read_covariances(cov_path, est) if cov_path.is_file() else None
    return est, with_cov, report


def read_profile(path: Path) -> dict[str, np.ndarray] | None:
    """profile.csv's columns by name (header line, then numbers; empty cells NaN); None if absent."""
    path = Path(path)
    if not path.is_file():
        return None
    columns = read_csv_columns(path)
    for name in ("chainage_m", "ovality"):
        if name not in columns:
            raise InputError(f"{path}: no column '{name}'")
    return columns


def read_truth(truth_dir: Path) -> tuple[Trajectory, dict[str, Any]]:
    """True poses (truth.tum) and the pipe description (truth.json)."""
    truth_dir = Path(truth_dir)
    poses = read_tum(_require(truth_dir / "truth.tum"))
    truth = read_json(
        truth_dir / "truth.json",
        {"diameter_m": "a number", "pieces": "a list", "anomalies": "a list"},
    )
    return poses, truth
