"""Monte-Carlo consistency of the graph estimator: is its stated uncertainty honest?

Run: ``.venv/bin/python benchmarks/consistency.py [--scenario pirate] [--seeds 1 20]
[--set robot.travel_m=0.6 ...] [--mode batch] [--work DIR] [--json FILE]``.

For each seed the scenario (with the ``--set`` overrides, by default a short
straight stretch at 0.2 m/s so 20 seeds take minutes) is simulated, the
estimator runs on it, and the run is scored against the truth:

* diameter: the length-weighted straight-piece diameter and its σ (the
  pieces' marginal σ combined as for a weighted mean); whether the true
  diameter lies within ±2σ.  For an honest σ that holds in ~95 % of seeds
  (the issue's bar: at least 17 of 20);
* NEES: mean over the poses of ``Log(T_est⁻¹ T_true)ᵀ P⁻¹ Log(…)`` without
  alignment (:func:`pipeslam.evaluation.consistency.nees`), which for a
  consistent 6-DoF estimate averages 6 (the bar: between 3 and 12).
"""

from __future__ import annotations

import argparse
import json
import logging
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from pipeslam.evaluation.consistency import nees
from pipeslam.io.atomic import write_json
from pipeslam.io.tum import read_tum
from pipeslam.pipeline import estimate, resolve_config
from pipeslam.sim import load_scenario, write_simulation

log = logging.getLogger("consistency")

DEFAULT_SETS = ["robot.travel_m=0.6", "robot.speed_mps=0.2", "robot.stops=[]"]


def _diameter(products: Any) -> tuple[float, float]:
    """Length-weighted diameter of the pieces with a finite σ, and its σ (independent pieces)."""
    pieces = [p for p in products.pieces if np.isfinite(p.radius_sigma_m) and p.bend_angle_deg is None]
    if not pieces:
        pieces = [p for p in products.pieces if np.isfinite(p.radius_sigma_m)]
    w = np.array([max(p.end_m - p.start_m, 1e-3) for p in pieces])
    w = w / w.sum()
    d = 2.0 * np.array([p.radius_m for p in pieces])
    s = 2.0 * np.array([p.radius_sigma_m for p in pieces])
    return float(w @ d), float(np.sqrt(np.sum((w * s) ** 2)))


def run_seed(scenario: str, sets: list[str], seed: int, mode: str, work: Path) -> dict[str, Any]:
    """Simulate one seed, estimate, and score diameter and NEES against the truth."""
    mission = work / f"{scenario}_{seed}"
    if not (mission / "truth.json").exists():
        write_simulation(load_scenario(scenario, sets), mission, seed=seed)
    products = estimate(mission, resolve_config(mission), mode=mode)  # type: ignore[arg-type]
    true_d = float(json.loads((mission / "truth.json").read_text())["diameter_m"])
    d, sigma = _diameter(products)
    cons = nees(products.trajectory, read_tum(mission / "truth.tum"))
    return {
        "seed": seed,
        "diameter_error_m": d - true_d,
        "diameter_sigma_m": sigma,
        "within_2sigma": bool(abs(d - true_d) <= 2.0 * sigma),
        "mean_nees_unaligned": float(cons["unaligned"]["mean_nees"]),
        "mean_nees_aligned": float(cons["aligned"]["mean_nees"]),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="pirate")
    parser.add_argument("--seeds", type=int, nargs=2, default=(1, 20), metavar=("FIRST", "LAST"))
    parser.add_argument("--set", dest="sets", action="append", default=None, help="scenario override key=value")
    parser.add_argument("--mode", default="batch", choices=("batch", "online"))
    parser.add_argument("--work", type=Path, default=None, help="folder for the simulated missions (reused)")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(name)s: %(message)s")
    sets = DEFAULT_SETS if args.sets is None else args.sets
    with tempfile.TemporaryDirectory() as tmp:
        work = args.work or Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        rows = []
        for seed in range(args.seeds[0], args.seeds[1] + 1):
            row = run_seed(args.scenario, sets, seed, args.mode, work)
            log.info(
                "seed %3d  diameter error %+.3f mm (2σ %.3f mm) %s  NEES %.2f (aligned %.2f)",
                seed, row["diameter_error_m"] * 1e3, 2e3 * row["diameter_sigma_m"],
                "in" if row["within_2sigma"] else "OUT", row["mean_nees_unaligned"], row["mean_nees_aligned"],
            )
            rows.append(row)
    within = sum(r["within_2sigma"] for r in rows)
    nees_mean = float(np.mean([r["mean_nees_unaligned"] for r in rows]))
    summary = {"scenario": args.scenario, "sets": sets, "mode": args.mode, "seeds": rows,
               "within_2sigma": within, "n": len(rows), "mean_nees_unaligned": nees_mean}
    log.info("true diameter within ±2σ in %d of %d seeds; mean unaligned NEES %.2f (consistent: 6)",
             within, len(rows), nees_mean)
    if args.json is not None:
        write_json(args.json, summary)


if __name__ == "__main__":
    main()
