"""Scoring one run folder against one truth folder: the content of ``eval.json``.

``eval.json`` (lengths in metres, angles in degrees where a key says ``_deg``)::

    {"run": str, "truth": str,
     "trajectory": {"matched_poses", "estimated_poses", "true_poses", "max_dt_s",
                    "ape_unaligned": {"rmse_m", "mean_m", "max_m", "along_track_rmse_m",
                                      "along_track_mean_m", "cross_track_rmse_m", "rotation_rmse_deg"},
                    "ape_aligned": {... the same, "alignment", "T_align"},
                    "rpe": {"delta", "delta_unit", "delta_m", "rmse_m", "mean_m", "pairs", ["note"]}},
     "diameter": {"value_m", "true_m", "error_m", "precision_2sigma_m", "covered",
                  "pieces_rmse_m", "pieces_covered_fraction", "pieces": [...]} | null,
     "ovality": {"pieces": [{"index", "start_m", "end_m", "true_ovality", "profile_ovality",
                             "profile_error_pp", "segment_ovality", "segment_error_pp"}],
                 "oval_max_error_pp", "tolerance_pp", "passed"},
     "profile": {"slices", "error_mean_m", "error_rmse_m", "sigma_median_m", "rms_z",
                 "within_2sigma"} | null,
     "anomalies": {"precision", "recall", "f1", "tolerance_m", "true", "reported", "matched",
                   "chainage_rmse_m", "clock_rmse_deg", "depth_rmse_m", "matches": [...],
                   "missed": [...], "false": [...], "per_kind": {...}, "ends": {...} | null,
                   "issue_check": {...}, "trajectory_chainage_rmse_m", "residual_chainage_rmse_m"} | null,
     "consistency": {"poses", "dof", "chi2_95",
                     "unaligned": {"mean_nees", "ratio_to_dof", "median_nees", "fraction_within_95"},
                     "aligned": {... the same, "alignment", "T_align"}} | null,
     "notes": [str]}
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from pipeslam.errors import InputError
from pipeslam.evaluation.anomalies import (
    attribute_to_trajectory,
    match_anomalies,
    tolerance_check,
    trajectory_chainage_shift,
)
from pipeslam.evaluation.consistency import nees
from pipeslam.evaluation.diameter import diameter_errors
from pipeslam.evaluation.inputs import read_profile, read_run, read_truth
from pipeslam.evaluation.ovality import ovality_errors
from pipeslam.evaluation.profile import profile_consistency
from pipeslam.evaluation.trajectory import trajectory_errors
from pipeslam.types import Trajectory

__all__ = ["evaluate_run"]


def evaluate_run(
    run_dir: Path | str,
    truth_dir: Path | str,
    *,
    anomaly_tolerance_m: float = 0.10,
    max_dt_s: float = 0.01,
) -> dict[str, Any]:
    """Score the run in ``run_dir`` against the simulation truth in ``truth_dir``.

    Parameters
    ----------
    run_dir
        A ``pipeslam run`` output folder (``trajectory.tum``, ``report.json``,
        optionally ``covariance.npz``).
    truth_dir
        A ``pipeslam simulate`` folder (``truth.tum``, ``truth.json``).
    anomaly_tolerance_m
        Largest chainage difference of an anomaly match, metres.
    max_dt_s
        Stamp tolerance when pairing estimated and true poses, seconds.

    Returns
    -------
    dict
        ``run``, ``truth``, ``trajectory`` (see
        :func:`~pipeslam.evaluation.trajectory.trajectory_errors`),
        ``diameter`` (:func:`~pipeslam.evaluation.diameter.diameter_errors`),
        ``ovality`` (:func:`~pipeslam.evaluation.ovality.ovality_errors`, from
        profile.csv when the run has one), ``profile``
        (:func:`~pipeslam.evaluation.profile.profile_consistency`: the clean
        slices' diameter errors in their own σ; null without profile.csv),
        ``anomalies`` (:func:`~pipeslam.evaluation.anomalies.match_anomalies`
        at ``anomaly_tolerance_m``, with ``issue_check``:
        :func:`~pipeslam.evaluation.anomalies.tolerance_check` at 5 cm, 20°,
        2 mm; each match with ``trajectory_shift_m`` and
        ``residual_chainage_error_m`` from
        :func:`~pipeslam.evaluation.anomalies.attribute_to_trajectory` and their
        RMS as ``trajectory_chainage_rmse_m`` / ``residual_chainage_rmse_m``,
        null with a note when truth.json has no centreline),
        ``consistency`` (:func:`~pipeslam.evaluation.consistency.nees`) and
        ``notes``.  A section is null, with a note saying why, when the run
        lacks what it needs (covariance.npz; report.json's ``diameter`` or
        ``anomalies``).

    Raises
    ------
    InputError
        Missing trajectory.tum, report.json, truth.tum or truth.json; malformed
        files or keys (named in the message); no time overlap.
    """
    run_dir, truth_dir = Path(run_dir), Path(truth_dir)
    truth_poses, truth = read_truth(truth_dir)
    est, est_with_cov, report = read_run(run_dir)
    notes: list[str] = []
    trajectory = trajectory_errors(est, truth_poses, max_dt_s=max_dt_s)
    if "note" in trajectory["rpe"]:
        notes.append(f"rpe: {trajectory['rpe']['note']}")
    consistency = None
    if est_with_cov is None:
        notes.append(
            f"consistency: {run_dir / 'covariance.npz'} not found or all NaN, NEES not computed"
        )
    else:
        try:
            consistency = nees(est_with_cov, truth_poses, max_dt_s=max_dt_s)
        except InputError as err:
            raise InputError(f"{run_dir / 'covariance.npz'}: {err}") from err
    anomalies = None
    if report.get("anomalies") is None:
        notes.append(f"anomalies: {run_dir / 'report.json'} has no 'anomalies', not scored")
    else:
        anomalies = match_anomalies(report["anomalies"], truth["anomalies"], anomaly_tolerance_m)
        anomalies["issue_check"] = tolerance_check(anomalies)
        _attribute(anomalies, est, truth_poses, truth, notes, max_dt_s)
        if anomalies["ends"] is not None and anomalies["ends"]["count"]:
            notes.append(
                f"anomalies: {anomalies['ends']['count']} true 'end' kept out of recall "
                "(the run reports no ends)"
            )
    diameter = None
    if (report.get("diameter") or {}).get("value_m") is None:
        notes.append(f"diameter: {run_dir / 'report.json'} has no 'diameter.value_m', not scored")
    else:
        diameter = diameter_errors(report, truth)
    profile = read_profile(run_dir / "profile.csv")
    if profile is None:
        notes.append(f"ovality: {run_dir / 'profile.csv'} not found, scored from the segments only")
    ovality = ovality_errors(profile, report.get("segments") or [], truth["pieces"])
    return {
        "run": str(run_dir),
        "truth": str(truth_dir),
        "trajectory": trajectory,
        "diameter": diameter,
        "ovality": ovality,
        "profile": profile_consistency(profile, truth["pieces"], truth["anomalies"]),
        "anomalies": anomalies,
        "consistency": consistency,
        "notes": notes,
    }


def _attribute(
    anomalies: dict[str, Any],
    est: Trajectory,
    truth_poses: Trajectory,
    truth: dict[str, Any],
    notes: list[str],
    max_dt_s: float,
) -> None:
    """Split each match's chainage error into the trajectory's share and the analysis's (in place)."""
    line = truth.get("centerline") or {}
    xyz, s_line = line.get("xyz") or [], line.get("chainage_m") or []
    anomalies["trajectory_chainage_rmse_m"] = anomalies["residual_chainage_rmse_m"] = None
    if len(xyz) < 2:
        notes.append("anomalies: truth.json has no centerline, chainage errors not attributed")
        return
    s_true, shift = trajectory_chainage_shift(est, truth_poses, xyz, s_line, max_dt_s=max_dt_s)
    anomalies["matches"] = attribute_to_trajectory(anomalies["matches"], s_true, shift)
    for key, out in (
        ("trajectory_shift_m", "trajectory_chainage_rmse_m"),
        ("residual_chainage_error_m", "residual_chainage_rmse_m"),
    ):
        values = np.array([m[key] for m in anomalies["matches"]], dtype=float)
        values = values[np.isfinite(values)]
        anomalies[out] = float(np.sqrt(np.mean(values**2))) if values.size else None
