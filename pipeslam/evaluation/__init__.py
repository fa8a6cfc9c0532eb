"""Scoring a run against ground truth: trajectory, diameter, anomalies, covariance consistency.

``evaluate_run(run_dir, truth_dir)`` returns what ``pipeslam eval`` writes to
``eval.json``; the pure functions it is built from work on in-memory records.
"""

from pipeslam.evaluation.anomalies import circular_difference_deg, match_anomalies
from pipeslam.evaluation.association import Association, associate
from pipeslam.evaluation.consistency import adjoint, gauge_alignment, nees, nees_values, se3_log
from pipeslam.evaluation.diameter import diameter_errors, piece_diameter_errors
from pipeslam.evaluation.evaluate import evaluate_run
from pipeslam.evaluation.summary import summary_rows
from pipeslam.evaluation.trajectory import align_se3, trajectory_errors, truth_tangents

__all__ = [
    "Association",
    "adjoint",
    "align_se3",
    "associate",
    "circular_difference_deg",
    "diameter_errors",
    "evaluate_run",
    "gauge_alignment",
    "match_anomalies",
    "nees",
    "nees_values",
    "piece_diameter_errors",
    "se3_log",
    "summary_rows",
    "trajectory_errors",
    "truth_tangents",
]
