"""Monte-Carlo consistency of the graph estimator: is its stated uncertainty honest?

Run: ``.venv/bin/python benchmarks/consistency.py [--scenario lab] [--seeds 101 120]
[--short] [--set robot.travel_m=0.6 ...] [--estimator-set estimator.key=value ...]
[--mode batch] [--work DIR] [--out DIR]``, or ``--missions DIR ...`` to score
simulated mission folders already written (held-out ones).

For each seed the scenario (as built in; ``--short`` turns it into a 0.6 m
straight stretch at 0.2 m/s, and ``--set`` adds scenario overrides) is
simulated, the estimator runs on it, and the run is scored against the truth:

* diameter: the length-weighted straight-piece diameter ``d̂`` and its σ (the
  pieces' marginal σ combined as for a weighted mean, as report.json does),
  the normalised error ``z = (d̂ − d)/σ`` and whether ``|z| ≤ 2``.  Over the
  seeds an honest σ gives ``rms(z) ≈ 1`` and ``|z| ≤ 2`` in ~95 % of them
  (the issue's bar: at least 17 of 20);
* NEES (:func:`pipeslam.evaluation.consistency.nees`): mean over the poses of
  ``Log(T_est⁻¹ T_true)ᵀ P⁻¹ Log(…)`` unaligned (the map frame is defined) and
  aligned, 6 for a consistent 6-DoF estimate (the bar: between 3 and 12), and
  its one-dof split into roll, pitch, yaw, along, lateral, vertical (1 each);
* APE aligned and unaligned with the along / cross-track split, as ``pipeslam eval``.

Writes ``consistency.json`` (every seed and the summary) and
``consistency.md`` (one table) into ``--out``.
"""

from __future__ import annotations

import argparse
import json
import logging
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from pipeslam.evaluation.consistency import DIRECTIONS, nees
from pipeslam.evaluation.trajectory import trajectory_errors
from pipeslam.io.atomic import write_json, write_text
from pipeslam.io.tum import read_tum
from pipeslam.pipeline import estimate, resolve_config
from pipeslam.products import RunProducts
from pipeslam.sim import load_scenario, write_simulation

log = logging.getLogger("consistency")

SHORT_SETS = ["robot.travel_m=0.6", "robot.speed_mps=0.2", "robot.stops=[]"]


def mission_diameter(products: RunProducts) -> tuple[float, float]:
    """Length-weighted diameter (m) of the straight pieces with a finite σ, and its σ (pieces independent)."""
    pieces = [p for p in products.pieces if np.isfinite(p.radius_sigma_m) and p.kind == "straight"]
    if not pieces:
        return float("nan"), float("nan")
    w = np.array([max(p.end_m - p.start_m, 1e-3) for p in pieces])
    w = w / w.sum()
    d = 2.0 * np.array([p.radius_m for p in pieces])
    s = 2.0 * np.array([p.radius_sigma_m for p in pieces])
    return float(w @ d), float(np.sqrt(np.sum((w * s) ** 2)))


def run_seed(
    scenario: str, sets: list[str], estimator_sets: list[str], seed: int, mode: str, work: Path
) -> dict[str, Any]:
    """Simulate one seed (reused when ``work`` holds it), estimate, and score it against the truth."""
    mission = work / f"{Path(scenario).stem}_{seed}"
    if not (mission / "truth.json").exists():
        write_simulation(load_scenario(scenario, sets), mission, seed=seed)
    return score_mission(mission, estimator_sets, mode) | {"seed": seed}


def score_mission(mission: Path, estimator_sets: list[str], mode: str) -> dict[str, Any]:
    """Estimate one simulated mission folder (with truth.json, truth.tum) and score it; see the module docstring."""
    config = resolve_config(mission, overrides=estimator_sets)
    products = estimate(mission, config, mode=mode)  # type: ignore[arg-type]
    truth = read_tum(mission / "truth.tum")
    true_d = float(json.loads((mission / "truth.json").read_text())["diameter_m"])
    d, sigma = mission_diameter(products)
    cons = nees(products.trajectory, truth)
    ape = trajectory_errors(products.trajectory, truth)
    return {
        "seed": mission.name,
        "pieces": len(products.pieces),
        "diameter_error_m": d - true_d,
        "diameter_sigma_m": sigma,
        "z": (d - true_d) / sigma,
        "within_2sigma": bool(abs(d - true_d) <= 2.0 * sigma),
        "mean_nees_unaligned": float(cons["unaligned"]["mean_nees"]),
        "mean_nees_aligned": float(cons["aligned"]["mean_nees"]),
        "nees_by_direction": cons["unaligned"]["by_direction"],
        "fraction_within_95": float(cons["unaligned"]["fraction_within_95"]),
        "ape": {
            kind: {k: float(ape[f"ape_{kind}"][k]) for k in ("rmse_m", "along_track_rmse_m", "cross_track_rmse_m")}
            for kind in ("aligned", "unaligned")
        },
    }


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Coverage, rms(z), the errors' spread against the mean σ, NEES means and mean APE over the seeds."""
    err = np.array([r["diameter_error_m"] for r in rows])
    sig = np.array([r["diameter_sigma_m"] for r in rows])
    ape = {
        kind: {k: float(np.mean([r["ape"][kind][k] for r in rows])) for k in rows[0]["ape"][kind]}
        for kind in ("aligned", "unaligned")
    }
    return {
        "n": len(rows),
        "within_2sigma": int(sum(r["within_2sigma"] for r in rows)),
        "rms_z": float(np.sqrt(np.mean((err / sig) ** 2))),
        "error_mean_m": float(np.mean(err)),
        "error_rms_m": float(np.sqrt(np.mean(err**2))),
        "sigma_rms_m": float(np.sqrt(np.mean(sig**2))),
        "mean_nees_unaligned": float(np.mean([r["mean_nees_unaligned"] for r in rows])),
        "mean_nees_aligned": float(np.mean([r["mean_nees_aligned"] for r in rows])),
        "nees_by_direction": {d: float(np.mean([r["nees_by_direction"][d] for r in rows])) for d in DIRECTIONS},
        "ape_mean": ape,
    }


def markdown(summary: dict[str, Any], rows: list[dict[str, Any]]) -> str:
    """One table row per seed (µm, mm) and the summary line."""
    head = (
        "| seed | diameter error µm | σ µm | z | in ±2σ | NEES unal. / al. | "
        + " / ".join(DIRECTIONS)
        + " | APE al. / unal. mm | cross al. / unal. mm |\n|"
        + "---|" * 9
        + "\n"
    )
    lines = []
    for r in rows:
        by = " / ".join(f"{r['nees_by_direction'][d]:.2f}" for d in DIRECTIONS)
        a, u = r["ape"]["aligned"], r["ape"]["unaligned"]
        lines.append(
            f"| {r['seed']} | {r['diameter_error_m'] * 1e6:+.1f} | {r['diameter_sigma_m'] * 1e6:.1f} | "
            f"{r['z']:+.2f} | {'yes' if r['within_2sigma'] else 'NO'} | "
            f"{r['mean_nees_unaligned']:.2f} / {r['mean_nees_aligned']:.2f} | {by} | "
            f"{a['rmse_m'] * 1e3:.1f} / {u['rmse_m'] * 1e3:.1f} | "
            f"{a['cross_track_rmse_m'] * 1e3:.1f} / {u['cross_track_rmse_m'] * 1e3:.1f} |"
        )
    s = summary
    by = " / ".join(f"{s['nees_by_direction'][d]:.2f}" for d in DIRECTIONS)
    tail = (
        f"\n\n{s['within_2sigma']} of {s['n']} inside ±2σ; rms(z) {s['rms_z']:.2f}; error rms "
        f"{s['error_rms_m'] * 1e6:.1f} µm (mean {s['error_mean_m'] * 1e6:+.1f}) against σ rms "
        f"{s['sigma_rms_m'] * 1e6:.1f} µm; mean NEES unaligned {s['mean_nees_unaligned']:.2f} "
        f"(÷6 = {s['mean_nees_unaligned'] / 6:.2f}), aligned {s['mean_nees_aligned']:.2f}; "
        f"per direction {by} (1 each).\n"
    )
    return head + "\n".join(lines) + tail


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="lab", help="built-in scenario name or YAML file")
    parser.add_argument("--seeds", type=int, nargs=2, default=(101, 120), metavar=("FIRST", "LAST"))
    parser.add_argument("--short", action="store_true", help="a 0.6 m straight stretch at 0.2 m/s, no stops")
    parser.add_argument("--set", dest="sets", action="append", default=[], help="scenario override key=value")
    parser.add_argument(
        "--estimator-set", dest="estimator_sets", action="append", default=[], help="config override key=value"
    )
    parser.add_argument(
        "--missions", type=Path, nargs="+", default=None, help="score these simulated mission folders instead"
    )
    parser.add_argument("--mode", default="batch", choices=("batch", "online"))
    parser.add_argument("--work", type=Path, default=None, help="folder for the simulated missions (reused)")
    parser.add_argument("--out", type=Path, default=None, help="folder for consistency.json and consistency.md")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(name)s: %(message)s")
    sets = (SHORT_SETS if args.short else []) + args.sets
    with tempfile.TemporaryDirectory() as tmp:
        work = args.work or Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        rows = []
        seeds = range(args.seeds[0], args.seeds[1] + 1) if args.missions is None else args.missions
        for seed in seeds:
            if isinstance(seed, Path):
                row = score_mission(seed, args.estimator_sets, args.mode)
            else:
                row = run_seed(args.scenario, sets, args.estimator_sets, seed, args.mode, work)
            log.info(
                "seed %s  diameter error %+.1f µm (σ %.1f µm, z %+.2f)  NEES %.2f (aligned %.2f)",
                row["seed"], row["diameter_error_m"] * 1e6, row["diameter_sigma_m"] * 1e6, row["z"],
                row["mean_nees_unaligned"], row["mean_nees_aligned"],
            )
            rows.append(row)
    summary = summarise(rows)
    log.info(
        "true diameter within ±2σ in %d of %d seeds, rms(z) %.2f; mean unaligned NEES %.2f (consistent: 6)",
        summary["within_2sigma"], summary["n"], summary["rms_z"], summary["mean_nees_unaligned"],
    )
    if args.out is not None:
        source = args.scenario if args.missions is None else [str(m) for m in args.missions]
        meta = {"scenario": source, "sets": sets, "estimator_sets": args.estimator_sets, "mode": args.mode}
        write_json(args.out / "consistency.json", meta | {"summary": summary, "seeds": rows})
        write_text(args.out / "consistency.md", markdown(summary, rows))


if __name__ == "__main__":
    main()
