"""Writing a run's files: the resolved config first, then every product, each atomically."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipeslam.config import PipeslamConfig, config_to_yaml
from pipeslam.io.atomic import atomic_path, write_json, write_text
from pipeslam.io.tum import write_tum
from pipeslam.products import RunProducts

__all__ = ["write_outputs"]


def write_outputs(out_dir: Path, products: RunProducts, config: PipeslamConfig, *, mission: Path) -> list[Path]:
    """Write ``config.yaml``, ``trajectory.tum``, ``covariance.npz`` and ``report.json``."""
    written = [write_text(out_dir / "config.yaml", f"# resolved config of the run on {mission}\n" + config_to_yaml(config))]
    written.append(write_tum(out_dir / "trajectory.tum", products.trajectory))
    traj = products.trajectory
    if traj.covariance is not None:
        with atomic_path(out_dir / "covariance.npz") as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, t=traj.t_ns * 1e-9, cov=traj.covariance)
        written.append(out_dir / "covariance.npz")
    report = {
        "method": products.method,
        "mode": products.mode,
        "poses": len(traj),
        "distance_m": traj.distance_m,
        "runtime_s": products.runtime_s,
        "notes": products.notes,
    }
    written.append(write_json(out_dir / "report.json", report))
    return written
