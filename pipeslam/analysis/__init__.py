"""Pipe analysis: centreline, profile, deviations, anomalies and segments from a run's products."""

from pipeslam.analysis.anomalies import Anomaly
from pipeslam.analysis.pipeline import PipeAnalysis, analyze

__all__ = ["Anomaly", "PipeAnalysis", "analyze"]
