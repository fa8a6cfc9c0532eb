"""The analysis on the true trajectory: which anomaly misses are the analysis's own.

Run: ``.venv/bin/python benchmarks/analysis_truth.py MISSION --out DIR [--set key=value ...]``
(``MISSION`` a ``pipeslam simulate`` folder with ``truth.tum`` and ``truth.json``).

1. The mission is estimated once by :func:`pipeslam.pipeline.estimate`
   (method ``pipeslam``, batch) and the products are cached in
   ``DIR/products.pkl`` (delete it to estimate again; ``--estimate-only`` stops here).
2. ``DIR/estimated/``: the run exactly as ``pipeslam run`` + ``pipeslam eval``
   make it (:func:`~pipeslam.analysis.windows.analyze_mission`,
   :func:`~pipeslam.report.write_run_outputs`, ``eval.json``).
3. ``DIR/truth/``: the same map points, each keyframe's points
   ``p_base = T_map_base_est[k]⁻¹ · p_map`` re-placed by the true pose
   ``T_map_base_true(t_k)`` (``truth.tum``, base frame; position linear,
   rotation spherical between its samples), the trajectory replaced by the
   true poses at the keyframe stamps (covariances kept), each estimated
   piece's axis frame moved by the correction ``T_true · T_est⁻¹`` of the
   keyframe nearest its axis; then the same analysis, outputs and eval.  The
   front end's point selection and deskew are the pipeline's own, so every
   miss left in ``truth/eval.json`` is the analysis's.

Prints one line per true anomaly for both runs: found or not, chainage,
clock and depth errors, and the issue check (5 cm, 20°, 2 mm).
"""

from __future__ import annotations

import argparse
import dataclasses
import pickle
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation, Slerp

from pipeslam.analysis.windows import analyze_mission
from pipeslam.evaluation import evaluate_run
from pipeslam.io.atomic import write_json
from pipeslam.io.tum import read_tum
from pipeslam.pipeline import estimate, resolve_config
from pipeslam.products import PieceEstimate, RunProducts
from pipeslam.report import write_run_outputs
from pipeslam.types import Trajectory

FloatArray = NDArray[np.float64]


def true_poses_at(truth: Trajectory, t_ns: NDArray[np.int64]) -> FloatArray:
    """``T_map_base`` (K, 4, 4) of ``truth`` at the stamps ``t_ns`` (clamped to its span)."""
    t = (truth.t_ns - truth.t_ns[0]).astype(float)
    q = np.clip((t_ns - truth.t_ns[0]).astype(float), t[0], t[-1])
    out = np.tile(np.eye(4), (len(q), 1, 1))
    out[:, :3, :3] = Slerp(t, Rotation.from_matrix(truth.T_map_base[:, :3, :3]))(q).as_matrix()
    for axis in range(3):
        out[:, axis, 3] = np.interp(q, t, truth.T_map_base[:, axis, 3])
    return out


def _moved_piece(piece: PieceEstimate, correction: FloatArray, positions: FloatArray) -> PieceEstimate:
    """The piece with its axis frame moved by the correction of the keyframe nearest its axis."""
    origin, direction = piece.T_map_axis[:3, 3], piece.T_map_axis[:3, 0]
    rel = positions - origin
    off_axis = np.linalg.norm(rel - np.outer(rel @ direction, direction), axis=1)
    near = np.flatnonzero(off_axis <= max(2.0 * piece.radius_m, off_axis.min() + 1e-9))
    k = int(near[np.argsort(rel[near] @ direction)[len(near) // 2]])
    return dataclasses.replace(piece, T_map_axis=correction[k] @ piece.T_map_axis)


def on_true_trajectory(products: RunProducts, truth: Trajectory) -> RunProducts:
    """The products with every keyframe's points, pose and pieces re-placed by the truth."""
    if products.point_pose_index is None:
        raise SystemExit("the products have no point_pose_index: keyframe points cannot be re-placed")
    T_est = products.trajectory.T_map_base
    T_true = true_poses_at(truth, products.trajectory.t_ns)
    correction = T_true @ np.linalg.inv(T_est)
    k = products.point_pose_index
    p = products.points_map
    points = np.einsum("nij,nj->ni", correction[k, :3, :3], p) + correction[k, :3, 3]
    positions = T_est[:, :3, 3]
    return dataclasses.replace(
        products,
        trajectory=Trajectory(products.trajectory.t_ns, T_true, products.trajectory.covariance),
        points_map=points,
        pieces=[_moved_piece(pc, correction, positions) for pc in products.pieces],
        notes=[*products.notes, "analysis_truth: map and trajectory re-placed on the true poses"],
    )


def _analyse(products: RunProducts, config: Any, out: Path, mission: Path) -> dict[str, Any]:
    write_run_outputs(out, products, analyze_mission(products, config), config)
    result = evaluate_run(out, mission)
    write_json(out / "eval.json", result)
    return result


def _lines(name: str, result: dict[str, Any]) -> list[str]:
    an = result["anomalies"]
    check = an["issue_check"]
    traj = result["trajectory"]
    ape = {k: traj[f"ape_{k}"] for k in ("aligned", "unaligned")}
    lines = [
        f"[{name}] P/R/F1 {an['precision']:.2f}/{an['recall']:.2f}/{an['f1']:.2f} "
        f"({an['matched']} of {an['true']} true, {an['reported']} reported); issue_check "
        f"{'PASS' if check['passed'] else 'FAIL'}; APE aligned / unaligned "
        + " / ".join(
            f"{a['rmse_m'] * 1e3:.1f} (along {a['along_track_rmse_m'] * 1e3:.1f}, "
            f"cross {a['cross_track_rmse_m'] * 1e3:.1f})"
            for a in ape.values()
        )
        + " mm"
    ]
    for m in an["matches"]:
        lines.append(
            "  found  {kind:10s} s={true_chainage_m:7.3f}  ds={chainage_error_m:+.4f} "
            "(traj {trajectory_shift_m:+.4f}, own {residual_chainage_error_m:+.4f})  "
            "dclock={c}  ddepth={d}".format(
                c="-" if m["clock_error_deg"] is None else f"{m['clock_error_deg']:+.1f}",
                d="-" if m["depth_error_m"] is None else f"{m['depth_error_m'] * 1e3:+.2f}mm",
                **{k: (m.get(k) if m.get(k) is not None else float("nan")) for k in m},
            )
        )
    lines += [f"  MISSED {a['kind']:10s} s={a['chainage_m']:7.3f}" for a in an["missed"]]
    lines += [f"  FALSE  {a['kind']:10s} s={a['chainage_m']:7.3f}" for a in an["false"]]
    lines += [f"  check: {f['kind']} at {f['true_chainage_m']:.3f}: {f['reason']}" for f in check["failures"]]
    ov = result.get("ovality") or {}
    for p in ov.get("pieces") or []:
        if p["true_ovality"] > 0:
            lines.append(
                f"  ovality piece {p['index']} ({p['start_m']:.2f}-{p['end_m']:.2f} m): true "
                f"{100 * p['true_ovality']:.2f} %, profile {_pct(p['profile_ovality'])}, "
                f"segments {_pct(p['segment_ovality'])}"
            )
    return lines


def _pct(value: float | None) -> str:
    return "-" if value is None else f"{100 * value:.2f} %"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mission", type=Path)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--estimate-only", action="store_true")
    parser.add_argument("--skip-estimated", action="store_true", help="only the truth-placed analysis")
    args = parser.parse_args()
    config = resolve_config(args.mission, (), args.overrides)
    args.out.mkdir(parents=True, exist_ok=True)
    cache = args.out / "products.pkl"
    if cache.exists():
        with open(cache, "rb") as fh:
            products: RunProducts = pickle.load(fh)
    else:
        products = estimate(args.mission, config)
        with open(cache.with_suffix(".tmp"), "wb") as fh:
            pickle.dump(products, fh, protocol=pickle.HIGHEST_PROTOCOL)
        cache.with_suffix(".tmp").replace(cache)
    if args.estimate_only:
        return
    truth = read_tum(args.mission / "truth.tum")
    runs = [] if args.skip_estimated else [("estimated", products)]
    runs.append(("truth", on_true_trajectory(products, truth)))
    for name, prod in runs:
        for line in _lines(name, _analyse(prod, config, args.out / name, args.mission)):
            print(line)


if __name__ == "__main__":
    main()
