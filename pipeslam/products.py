"""What an estimator hands to the analysis and report stages.

Every method (pipeslam's graph in batch or online mode, and the baselines)
produces one :class:`RunProducts`; the analysis turns it into profile,
deviations and anomalies, and the report stage writes the contract's files.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from pipeslam.types import Trajectory

__all__ = ["PieceEstimate", "RunProducts"]


@dataclass(slots=True)
class PieceEstimate:
    """One pipe piece as the estimator sees it.

    ``T_map_axis`` is the piece's axis frame in the map frame (x along the
    axis in the direction of travel, origin on the axis); ``start_m``/``end_m``
    are chainages along the estimated axis; ``radius_sigma_m`` is the marginal
    1σ of the radius.  Bends carry their angle and bend radius when known.
    """

    index: int
    kind: Literal["straight", "bend", "junction"]
    start_m: float
    end_m: float
    T_map_axis: NDArray[np.float64]
    radius_m: float
    radius_sigma_m: float
    bend_angle_deg: float | None = None
    bend_radius_m: float | None = None


@dataclass(slots=True)
class RunProducts:
    """A finished estimate: trajectory, map points and pipe pieces.

    ``trajectory`` holds the keyframe (or every) pose with its covariance where
    the method has one; ``points_map`` (N, 3) the fused cloud in the map frame;
    ``point_sigma_m`` (N,) each point's predicted radial noise (float32 from pipeslam, or None);
    ``point_pose_index`` (N,) the trajectory index each point was seen from;
    ``weak_information`` (K, 6) per keyframe the eigenvalues of the front end's
    registration information (ascending), where the method has them;
    ``keyframe_update_s`` (K,) the processing time of each keyframe (front end
    and graph update), for the online mode's latency figures;
    ``keyframe_cpu_s`` (≤ K,) per keyframe closed while messages were fed, the
    CPU time this thread spent on the messages since the previous one closed
    (the work without a shared machine's waits; the first holds the start-up).
    """

    method: str
    mode: Literal["batch", "online"]
    sensor: Literal["lidar", "ring", "none"]
    trajectory: Trajectory
    points_map: NDArray[np.float64]
    point_sigma_m: NDArray[np.floating[Any]] | None = None
    point_pose_index: NDArray[np.int64] | None = None
    pieces: list[PieceEstimate] = field(default_factory=list)
    weak_information: NDArray[np.float64] | None = None
    runtime_s: float = 0.0
    keyframe_update_s: NDArray[np.float64] | None = None
    keyframe_cpu_s: NDArray[np.float64] | None = None
    notes: list[str] = field(default_factory=list)
