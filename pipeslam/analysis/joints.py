"""Joint gaps: narrow circumferential bands where the wall steps outward.

A joint gap between two pipe pieces is often narrower than a wall-grid cell
(1 cm against 2 cm), so it is found on rings of ``joint_bin_m`` along the
axis instead: over each window of two neighbouring rings, f = the points
deeper outward than ``t = max(detect_depth_m, 3 σ_point)`` (σ_point the
robust spread of single points' deviations) over the mean count of one ring
(so a gap split by a ring edge counts fully).  A clean wall has f ≈ 0 (a 3σ
tail); a gap as wide as a ring has f ≈ the share of its points past t.  Runs of windows
with f ≥ ``joint_min_fraction`` that are at most ``joint_max_length_m`` long,
whose outward points fill at least ``joint_min_width_deg`` of the clock (in
30° sectors) and that lie inside the survey (half a profile step from its
ends) are joints.  Depth is the median deviation of the outward points (m,
negative = outward), chainage the middle of the run.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import label

from pipeslam.analysis.anomalies import Anomaly
from pipeslam.config import AnalysisConfig

__all__ = ["detect_joints"]

FloatArray = NDArray[np.floating[Any]]


def detect_joints(
    chainage_m: FloatArray,
    clock_deg: FloatArray,
    deviation_m: FloatArray,
    point_sigma_m: float,
    span_m: tuple[float, float],
    cfg: AnalysisConfig,
) -> list[Anomaly]:
    """Joint gaps along the pipe (see module docstring); ``span_m`` is the surveyed chainage range."""
    step = cfg.joint_bin_m
    ok = np.isfinite(deviation_m)
    s, clock, dev = chainage_m[ok], clock_deg[ok], deviation_m[ok]
    s0 = float(np.floor(s.min() / step) * step)
    n = int(np.floor((s.max() - s0) / step)) + 1
    ring = np.floor((s - s0) / step).astype(np.int64)
    out = dev < -max(cfg.detect_depth_m, 3.0 * point_sigma_m)
    total = np.bincount(ring, minlength=n + 1).astype(float)
    n_out = np.bincount(ring, weights=out.astype(float), minlength=n + 1)
    # outward points in a window of two rings per mean ring count: a gap split by a ring edge counts fully
    frac = (n_out[:-1] + n_out[1:]) / np.maximum(0.5 * (total[:-1] + total[1:]), 1.0)
    total = total[:-1]
    sector = np.floor(clock / 30.0).astype(np.int64) % 12
    per_sector = np.bincount(ring[out] * 12 + sector[out], minlength=(n + 1) * 12).reshape(
        n + 1, 12
    )
    per_sector = per_sector[:-1] + per_sector[1:]
    centre = s0 + (np.arange(n) + 1.0) * step  # window k spans rings k and k + 1
    margin = 0.5 * cfg.profile_step_m
    inside = (centre > span_m[0] + margin) & (centre < span_m[1] - margin) & (total >= 20)
    runs, n_runs = label(inside & (frac >= cfg.joint_min_fraction))
    joints: list[Anomaly] = []
    for k in range(1, n_runs + 1):
        idx = np.flatnonzero(runs == k)
        length = max(len(idx) - 1, 1) * step
        width = 30.0 * np.count_nonzero(per_sector[idx].sum(axis=0) >= 2)
        if length > cfg.joint_max_length_m or width < cfg.joint_min_width_deg:
            continue
        in_run = out & np.isin(ring, np.concatenate([idx, idx + 1]))
        start, end = (
            s0 + (idx[0] + 1) * step - 0.5 * length,
            s0 + (idx[-1] + 1) * step + 0.5 * length,
        )
        start, end = 0.5 * (start + end) - 0.5 * length, 0.5 * (start + end) + 0.5 * length
        joints.append(
            Anomaly(
                "joint_gap",
                0.5 * (start + end),
                0.0,
                float(np.median(dev[in_run])),
                length,
                width,
                start,
                end,
                {"outward_fraction": float(frac[idx].max())},
            )
        )
    return joints
