"""The run's files: the contract's outputs plus what ``pipeslam report DIR`` needs to redraw.

| file | content |
|---|---|
| ``report.json`` | contract numbers + method, sensor, notes, segments with sources, pieces, noise |
| ``trajectory.tum`` | base poses in the map frame |
| ``covariance.npz`` | ``t`` (N,) s, ``cov`` (N, 6, 6) [rx ry rz tx ty tz] (NaN where the method has none) |
| ``map.ply`` (+ ``.pcd``/``.las``) | map points with ``deviation_m`` and colour |
| ``profile.csv`` | contract columns first, then capacity_loss, n_points |
| ``centerline.csv`` | chainage_m, axis point, tangent, up, radius_m per station |
| ``keyframes.npz`` | ``t_ns``, ``T_map_base``, ``covariance``, ``weak_information`` (when present) |
| ``wall.npz`` | the unrolled wall grid, a plotting sample of the map, anomaly cross-sections |
| ``config.yaml`` | the resolved configuration |
| ``report.html`` | rendered from the files above (:func:`pipeslam.report.html.rebuild_report`) |

Every file is written atomically (:mod:`pipeslam.io.atomic`), the estimate's
(trajectory, covariance, keyframes) first and the map last but the report:
the clouds are streamed in chunks with their colours computed per chunk
(:mod:`pipeslam.report.clouds`), so writing adds ~70 MB whatever the map's
size.  A run whose analysis failed still gets its estimate's files and a
map with unknown (NaN) deviations (:func:`write_unanalysed_outputs`).
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np

from pipeslam.analysis.harmonics import evaluate
from pipeslam.analysis.pipeline import PipeAnalysis
from pipeslam.analysis.profile import PROFILE_COLUMNS
from pipeslam.config import PipeslamConfig, config_to_yaml
from pipeslam.io.atomic import atomic_write, write_json, write_text
from pipeslam.io.tum import write_tum
from pipeslam.products import RunProducts
from pipeslam.report.clouds import colouring, write_las, write_pcd, write_ply
from pipeslam.report.html import rebuild_report

__all__ = ["report_dict", "write_run_outputs", "write_unanalysed_outputs"]

_SECTION_KINDS = ("dent", "obstacle", "deposit", "joint_gap", "junction")


def report_dict(products: RunProducts, analysis: PipeAnalysis) -> dict[str, Any]:
    """The content of report.json: the contract's keys first, then details."""
    d, sd = analysis.diameter_m, analysis.diameter_sigma_m
    return {
        "diameter": {"value_m": d, "sigma_m": sd, "precision_2sigma_m": 2 * sd},
        "rmse_m": analysis.rmse_m,
        "segments": [s.to_dict() for s in analysis.segments],
        "anomalies": [a.to_dict() for a in analysis.anomalies],
        "poses": len(products.trajectory),
        "distance_m": products.trajectory.distance_m,
        "runtime_s": products.runtime_s,
        "mode": products.mode,
        "method": products.method,
        "sensor": products.sensor,
        "points": len(products.points_map),
        "wall_noise_sigma_m": analysis.noise_sigma_m,
        "chainage_span_m": [
            float(np.nanmin(analysis.coords.chainage_m)),
            float(np.nanmax(analysis.coords.chainage_m)),
        ],
        "pieces": [
            {
                "index": p.index,
                "kind": p.kind,
                "start_m": p.start_m,
                "end_m": p.end_m,
                "diameter_m": 2 * p.radius_m,
                "sigma_m": 2 * p.radius_sigma_m,
                "bend_angle_deg": p.bend_angle_deg,
                "bend_radius_m": p.bend_radius_m,
            }
            for p in products.pieces
        ],
        "notes": list(products.notes) + list(analysis.notes),
    }


def _csv(path: Path, header: tuple[str, ...], table: np.ndarray) -> Path:
    buf = io.StringIO()
    np.savetxt(buf, table, delimiter=",", fmt="%.9g", header=",".join(header), comments="")
    return write_text(path, buf.getvalue().replace("nan", ""))


def _npz(path: Path, **arrays: Any) -> Path:
    with atomic_write(path, "wb") as fh:
        np.savez_compressed(fh, **arrays)
    return path


def _wall_arrays(
    products: RunProducts, analysis: PipeAnalysis, config: PipeslamConfig
) -> dict[str, np.ndarray]:
    g, wc = analysis.grid, analysis.coords
    rng = np.random.default_rng(0)
    n = len(products.points_map)
    pick = np.sort(rng.choice(n, min(n, config.report.max_plot_points), replace=False))
    out: dict[str, np.ndarray] = {
        "grid_s0_m": np.array(g.s0_m),
        "grid_step_m": np.array(g.step_m),
        "grid_clock_step_deg": np.array(g.clock_step_deg),
        "grid_deviation_m": g.deviation_m.astype(np.float32),
        "grid_smoothed_m": g.smoothed_m.astype(np.float32),
        "sample_xyz": products.points_map[pick].astype(np.float32),
        "sample_deviation_m": analysis.deviation_m[pick].astype(np.float32),
    }
    idx, clock, rho, curves = [], [], [], []
    theta = np.radians(np.arange(0.0, 360.0, 1.0))
    ref, centres = analysis.sections.reference, analysis.sections.chainage_m
    good = np.isfinite(ref[:, 0])
    chosen = [a for a in analysis.anomalies if a.kind in _SECTION_KINDS][
        : config.report.max_sections
    ]
    half = max(config.analysis.grid_step_m, 0.02)
    for k, a in enumerate(chosen):
        sel = np.flatnonzero(np.abs(wc.chainage_m - a.chainage_m) <= half)
        sel = sel if len(sel) <= 4000 else rng.choice(sel, 4000, replace=False)
        idx.append(np.full(len(sel), k))
        clock.append(wc.clock_deg[sel])
        rho.append(wc.rho_m[sel])
        c = np.array(
            [np.interp(a.chainage_m, centres[good], ref[good, j]) for j in range(ref.shape[1])]
        )
        curves.append(evaluate(np.tile(c, (len(theta), 1)), theta))
    out["section_index"] = np.concatenate(idx).astype(np.int32) if idx else np.zeros(0, np.int32)
    out["section_clock_deg"] = (
        np.concatenate(clock).astype(np.float32) if clock else np.zeros(0, np.float32)
    )
    out["section_rho_m"] = (
        np.concatenate(rho).astype(np.float32) if rho else np.zeros(0, np.float32)
    )
    out["section_reference_m"] = np.array(curves, dtype=np.float32).reshape(len(curves), len(theta))
    out["section_anomaly"] = np.array([analysis.anomalies.index(a) for a in chosen], dtype=np.int32)
    return out


def _estimate_files(out: Path, products: RunProducts, config: PipeslamConfig) -> list[Path]:
    """trajectory.tum, covariance.npz (NaN where the method has none), keyframes.npz, config.yaml."""
    traj = products.trajectory
    cov = traj.covariance if traj.covariance is not None else np.full((len(traj), 6, 6), np.nan)
    weak = products.weak_information
    return [
        write_tum(out / "trajectory.tum", traj),
        _npz(out / "covariance.npz", t=traj.t_ns.astype(float) * 1e-9, cov=cov),
        _npz(
            out / "keyframes.npz",
            t_ns=traj.t_ns,
            T_map_base=traj.T_map_base,
            covariance=cov,
            weak_information=weak if weak is not None else np.zeros((0, 6)),
        ),
        write_text(out / "config.yaml", config_to_yaml(config)),
    ]


def _cloud_files(
    out: Path, products: RunProducts, deviation_m: np.ndarray, config: PipeslamConfig
) -> list[Path]:
    """map.ply and the extra formats, streamed with their colours computed per chunk."""
    colour = colouring(config.report.colormap, config.report.deviation_range_m)
    writers = {"ply": write_ply, "pcd": write_pcd, "las": write_las}
    return [
        writers[fmt](out / f"map.{fmt}", products.points_map, deviation_m, colour)
        for fmt in ("ply", *config.report.extra_cloud_formats)
    ]


def write_run_outputs(
    out_dir: Path | str, products: RunProducts, analysis: PipeAnalysis, config: PipeslamConfig
) -> list[Path]:
    """Write every output file of a run into ``out_dir`` (created) and return their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    colouring(config.report.colormap, config.report.deviation_range_m)  # a bad key fails first
    cl = analysis.centerline
    paths = _estimate_files(out, products, config)
    paths += [
        write_json(out / "report.json", report_dict(products, analysis)),
        _csv(out / "profile.csv", PROFILE_COLUMNS, analysis.profile.table()),
        _csv(
            out / "centerline.csv",
            ("chainage_m", "x", "y", "z", "tx", "ty", "tz", "ux", "uy", "uz", "radius_m"),
            np.column_stack([cl.chainage_m, cl.points_map, cl.tangent, cl.up, cl.radius_m]),
        ),
        _npz(out / "wall.npz", **_wall_arrays(products, analysis, config)),
    ]
    paths += _cloud_files(out, products, analysis.deviation_m, config)
    paths.append(rebuild_report(out))
    return paths


def write_unanalysed_outputs(
    out_dir: Path | str, products: RunProducts, config: PipeslamConfig, reason: str
) -> list[Path]:
    """The files of a run whose analysis failed: the estimate's, map.ply (NaN deviations), report.json.

    report.json holds the run's figures (poses, distance, runtime, points),
    its notes and ``analysis_error`` = ``reason``; there is no profile,
    anomaly or report.html, since there is no analysis to draw them from.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    traj = products.trajectory
    paths = _estimate_files(out, products, config)
    report = {
        "poses": len(traj),
        "distance_m": traj.distance_m,
        "runtime_s": products.runtime_s,
        "mode": products.mode,
        "method": products.method,
        "sensor": products.sensor,
        "points": len(products.points_map),
        "analysis_error": reason,
        "notes": list(products.notes),
    }
    paths.append(write_json(out / "report.json", report))
    unknown = np.full(len(products.points_map), np.nan, dtype=np.float32)
    return paths + _cloud_files(out, products, unknown, config)
