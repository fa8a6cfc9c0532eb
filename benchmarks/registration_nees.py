"""Is the LiDAR registration's information honest inside the pipeline?  NEES against the truth.

Run: ``.venv/bin/python benchmarks/registration_nees.py [--scenario lab] [--seeds 50 51]
[--prediction dead-reckoning|truth] [--set frontend.lidar.key=value ...] [--sim-set key=value ...]``.

For each seed the scenario is simulated (in memory), its encoder and IMU
are replayed into :class:`~pipeslam.estimation.deadreckoning.DeadReckoning`
exactly as ``pipeslam run`` feeds them, and
:class:`~pipeslam.frontend.lidar.LidarFrontend` runs on the scans with that
dead reckoning as its prediction (``--prediction truth``: the true motion
instead, to separate the prediction's share of the error).  Every
keyframe-to-keyframe registration ``T_prev_curr`` with information ``Λ``
is scored against the true relative pose: ``ξ = Log(T_true⁻¹ T_reg)`` in
``[rx ry rz tx ty tz]``, ``NEES = ξᵀ Λ ξ`` (6 for an honest 6-dof
information) and ``NEES/6``, whose mean and median should be near 1.  Also
printed: the rms of ``ξ`` along the information's eigen-directions in
claimed sigmas (weakest first), so a direction that is over- or
under-confident shows.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
from numpy.typing import NDArray

from pipeslam.config import load_config
from pipeslam.frontend.lidar import LidarFrontend
from pipeslam.sim import load_scenario, simulate_mission
from pipeslam.sim.replay import errors_in_claimed_sigmas, registration_errors, replay_sensors
from pipeslam.types import LidarScan


def mission_registration_errors(
    scenario: str,
    seed: int,
    *,
    prediction: str = "dead-reckoning",
    sets: list[str] | None = None,
    sim_sets: list[str] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Errors ``ξ`` (K, 6), informations (K, 6, 6) and truth-relative translations (K, 3) of one mission's registrations."""
    sim = simulate_mission(load_scenario(scenario, sim_sets or []), seed=seed)
    config = load_config(overrides=sets or [], base=sim.mission_config)
    records, dead_reckoning = replay_sensors(sim, config)
    scans = [r for r in records if isinstance(r, LidarScan)]
    poses_at = dead_reckoning.poses_at if prediction == "dead-reckoning" else sim.truth_pose
    frontend = LidarFrontend(config)
    keyframes = [kf for s in scans if (kf := frontend.add_scan(s, poses_at)) is not None]
    return registration_errors(keyframes, sim.truth_pose)


def summary(errors: NDArray[np.float64], informations: NDArray[np.float64]) -> dict[str, object]:
    """NEES/6 mean and median, the rms error in claimed sigmas per eigen-direction (weakest first),
    and the mean squared one over the four strongest (a straight pipe's two weakest, the slide and
    the roll, hold next to nothing and add next to nothing to the NEES)."""
    nees = np.einsum("ki,kij,kj->k", errors, informations, errors)
    z = errors_in_claimed_sigmas(errors, informations)
    return {
        "pairs": len(nees),
        "nees6_mean": float(np.mean(nees) / 6.0),
        "nees6_median": float(np.median(nees) / 6.0),
        "z_rms_by_eigen": np.sqrt(np.mean(np.square(z), axis=0)).round(2).tolist(),
        "z2_mean_strong4": float(np.mean(np.square(z)[:, 2:])),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="lab")
    parser.add_argument("--seeds", type=int, nargs="+", default=[50, 51])
    parser.add_argument(
        "--prediction", choices=("dead-reckoning", "truth"), default="dead-reckoning"
    )
    parser.add_argument("--set", action="append", default=[], help="config override (repeatable)")
    parser.add_argument("--sim-set", action="append", default=[], help="scenario override")
    args = parser.parse_args()
    all_e, all_i = [], []
    for seed in args.seeds:
        e, info, _ = mission_registration_errors(
            args.scenario, seed, prediction=args.prediction, sets=args.set, sim_sets=args.sim_set
        )
        all_e.append(e)
        all_i.append(info)
        print(json.dumps({"scenario": args.scenario, "seed": seed} | summary(e, info)))
    e, info = np.concatenate(all_e), np.concatenate(all_i)
    print(json.dumps({"scenario": args.scenario, "seeds": args.seeds} | summary(e, info)))


if __name__ == "__main__":
    main()
