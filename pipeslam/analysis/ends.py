"""The end of the surveyed pipe: an open end seen by a forward sensor."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from pipeslam.analysis.anomalies import Anomaly, survey_span
from pipeslam.analysis.deviation import WallGrid

__all__ = ["open_end"]

FloatArray = NDArray[np.floating[Any]]


def open_end(
    grid: WallGrid,
    chainage_m: FloatArray,
    pose_index: NDArray[np.int64],
    pose_chainage_m: FloatArray,
    min_travel_m: float,
) -> Anomaly | None:
    """An open pipe end: the far limit of view stays put while the robot drives on.

    For each pose k, ``far_k`` is the largest chainage of the points seen
    from it (``pose_index``).  Where the pipe continues, the far limit
    advances with the robot (slope ≈ 1 against the pose's chainage); where it
    ends, it stays at the end.  Over the second half of the poses (by
    chainage, spanning at least ``min_travel_m``) a fitted slope below 0.3
    means an end at the largest far limit of all poses (which must reach the well-seen
    wall, :func:`~pipeslam.analysis.anomalies.survey_span`, to
    within 0.1 m).  An end wall, seen or not, ends the view the same way.
    """
    far = np.full(len(pose_chainage_m), -np.inf)
    np.maximum.at(far, pose_index, chainage_m)
    late = np.isfinite(far) & (pose_chainage_m >= np.median(pose_chainage_m))
    s_late = pose_chainage_m[late]
    if np.count_nonzero(late) < 3 or np.ptp(s_late) < min_travel_m:
        return None
    slope = np.polyfit(s_late, far[late], 1)[0]
    _, surveyed_end = survey_span(grid)
    end = float(np.max(far[np.isfinite(far)]))
    if slope >= 0.3 or end < surveyed_end - 0.1:
        return None
    return Anomaly(
        "end", end, 0.0, 0.0, 0.0, 360.0, end, end, {"open": 1.0, "far_limit_slope": float(slope)}
    )
