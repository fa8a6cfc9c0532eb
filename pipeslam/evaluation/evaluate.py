"""Scoring one run folder against one truth folder: the content of ``eval.json``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pipeslam.errors import InputError
from pipeslam.evaluation.anomalies import match_anomalies
from pipeslam.evaluation.consistency import nees
from pipeslam.evaluation.diameter import diameter_errors
from pipeslam.evaluation.inputs import read_run, read_truth
from pipeslam.evaluation.trajectory import trajectory_errors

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
        ``anomalies`` (:func:`~pipeslam.evaluation.anomalies.match_anomalies`),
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
        notes.append(f"consistency: {run_dir / 'covariance.npz'} not found, NEES not computed")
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
    return {
        "run": str(run_dir),
        "truth": str(truth_dir),
        "trajectory": trajectory,
        "diameter": diameter,
        "anomalies": anomalies,
        "consistency": consistency,
        "notes": notes,
    }
