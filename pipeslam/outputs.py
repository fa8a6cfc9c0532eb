"""Outputs of a run without a map (no LiDAR or ring): trajectory, covariance, a short report."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipeslam.io.atomic import atomic_path, write_json
from pipeslam.io.tum import write_tum
from pipeslam.products import RunProducts

__all__ = ["write_trajectory_outputs"]


def write_trajectory_outputs(out_dir: Path, products: RunProducts) -> list[Path]:
    """Write ``trajectory.tum``, ``covariance.npz`` (when the method has one) and ``report.json``."""
    traj = products.trajectory
    written = [write_tum(out_dir / "trajectory.tum", traj)]
    if traj.covariance is not None:
        with atomic_path(out_dir / "covariance.npz") as tmp, open(tmp, "wb") as fh:
            np.savez(fh, t=traj.t_ns * 1e-9, cov=traj.covariance)
        written.append(out_dir / "covariance.npz")
    report = {
        "method": products.method,
        "mode": products.mode,
        "sensor": products.sensor,
        "poses": len(traj),
        "distance_m": traj.distance_m,
        "runtime_s": products.runtime_s,
        "notes": products.notes,
    }
    written.append(write_json(out_dir / "report.json", report))
    return written
