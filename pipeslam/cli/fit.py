"""`pipeslam fit CLOUD`: one cylinder fitted to one point cloud, as JSON."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from pipeslam.analysis.segmentation import CylinderSearch, find_cylinder
from pipeslam.io.atomic import write_json
from pipeslam.io.clouds import Cloud, load_cloud


def fit_summary(path: Path, cloud: Cloud, search: CylinderSearch) -> dict[str, Any]:
    """The JSON document of one fit: axis, diameter with its 2σ precision, σ0, RMSE, counts."""
    fit = search.fit
    return {
        "file": str(path),
        "method": search.method,
        "axis": {"point": fit.point.tolist(), "direction": fit.direction.tolist()},
        "radius_m": fit.radius_m,
        "radius_sigma_m": fit.radius_sigma_m,
        "diameter": {
            "value_m": fit.diameter_m,
            "sigma_m": 2.0 * fit.radius_sigma_m,
            "precision_2sigma_m": fit.diameter_precision_2sigma_m,
        },
        "sigma0_m": fit.sigma0_m,
        "rmse_m": fit.rmse_m,
        "inliers": int(fit.inliers.sum()),
        "points_used": len(search.indices),
        "points_read": len(cloud.points) + cloud.n_dropped,
        "points_dropped_nonfinite": cloud.n_dropped,
        "planes_removed": len(search.planes),
        "converged": fit.converged,
        "iterations": fit.n_iterations,
        "covariance": {
            "parameters": ["Y0_m", "Z0_m", "R_m", "phi_rad", "theta_rad"],
            "T_world_fit": fit.T_world_fit.tolist(),
            "matrix": fit.covariance.tolist(),
        },
    }


def command(
    cloud: Annotated[Path, typer.Argument(help="Point cloud: PLY, PCD, LAS/LAZ, XYZ, CSV or TXT.")],
    radius_range: Annotated[
        tuple[float, float] | None,
        typer.Option(
            "--radius-range",
            metavar="MIN MAX",
            help="Allowed radius in metres; with it, large planes and clutter are removed first.",
        ),
    ] = None,
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="Write the JSON here (atomically).")
    ] = None,
    paper: Annotated[
        bool, typer.Option("--paper", help="Refine with the LiDAR paper's unweighted LM.")
    ] = False,
) -> None:
    """Fit a cylinder: axis point and direction, diameter with its 2σ precision, σ0, RMSE, inliers."""
    data = load_cloud(cloud)
    search = find_cylinder(data.points, radius_range=radius_range, paper=paper)
    summary = fit_summary(cloud, data, search)
    if out is not None:
        write_json(out, summary)
    else:
        sys.stdout.write(json.dumps(summary, indent=2) + "\n")
