"""Open pipe ends in the LiDAR graph: a keyframe's rim measurement tied to an end landmark.

A keyframe whose local fit the front end calls ``end`` has its rim measured
(:func:`pipeslam.estimation.pipe_end.rim_measurement`, from its pre-voxel wall
points within ``estimator.pipe_end_band_rel`` radii of the fitted wall): an
axis point ``q_base`` and direction ``d_base`` in the base frame. It enters
the graph as a pipe-end factor (:mod:`pipeslam.factors.pipe_end`) from the
pose ``X(k)`` (``T_map_base``) to an end landmark ``E(i)``, a map-frame point:
σ ``sigma_axial_m`` along the axis, ``estimator.pipe_end_sigma_cross_m`` across.

Consecutive keyframes share one landmark while their rims, placed in the map
at the poses' starting estimates (``q_map = R_map_base · q_base + t_map_base``),
stay within ``estimator.pipe_end_gate_m`` of it along the axis
(``|d_map · (q_map − E(i))|``); a gap in the sightings or a rim elsewhere
starts a new landmark at ``q_map``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import gtsam
import numpy as np
from numpy.typing import NDArray

from pipeslam.config import EstimatorConfig
from pipeslam.estimation.pipe_end import RimMeasurement, rim_measurement, rim_wall_points
from pipeslam.factors.keys import E, X
from pipeslam.factors.pipe_end import make_pipe_end_factor

if TYPE_CHECKING:
    from pipeslam.frontend.lidar import LidarKeyframe

__all__ = ["PipeEnds"]


class PipeEnds:
    """The rims the LiDAR keyframes see and the end landmarks ``E(i)`` they share.

    Parameters
    ----------
    est : EstimatorConfig
        The estimator's settings (``pipe_end*``).
    voxel_m : float
        The front end's voxel size: how far a raw point may sit from the voxelised wall.
    """

    def __init__(self, est: EstimatorConfig, voxel_m: float):
        self._est = est
        self._voxel_m = voxel_m
        self._end: tuple[int, int] | None = None  # (end index, last keyframe that saw it)
        self._n_ends = 0

    def measure(self, kf: LidarKeyframe, wall: NDArray[np.float64]) -> RimMeasurement | None:
        """The keyframe's rim (base frame), or None unless ``estimator.pipe_end`` and its fit ends.

        ``wall`` are the keyframe's voxelised wall points (base frame); the
        rim is measured on the raw points near them where the keyframe has them.
        """
        est = self._est
        if not (est.pipe_end and kf.fit is not None and kf.fit.shape == "end"):
            return None
        rim_points = wall if kf.points_raw_base is None else rim_wall_points(
            kf.points_raw_base, wall, kf.fit.point_base, kf.fit.direction_base, kf.fit.radius_m,
            band_m=est.pipe_end_band_rel * kf.fit.radius_m, reach_m=self._voxel_m,
        )
        return rim_measurement(
            rim_points, kf.fit.point_base, kf.fit.direction_base, tail_points=est.pipe_end_tail_points,
            n_sectors=est.pipe_end_sectors, min_sectors=est.pipe_end_min_sectors,
            min_points=est.pipe_end_min_points, sigma_floor_m=est.pipe_end_sigma_floor_m,
        )

    def add(
        self,
        factors: gtsam.NonlinearFactorGraph,
        values: gtsam.Values,
        stamps: dict[int, float],
        current: gtsam.Values,
        k: int,
        T_init: NDArray[np.float64],
        rim: RimMeasurement,
        distance: float,
    ) -> None:
        """The rim seen from X(k) as a pipe-end factor (:mod:`pipeslam.factors.pipe_end`).

        Consecutive keyframes share one end landmark ``E(i)`` while their rims
        (at the poses' current estimates) stay within ``estimator.pipe_end_gate_m``
        of it along the axis; a gap in the sightings or a rim elsewhere starts a new one.
        """
        est = self._est
        q_map = T_init[:3, :3] @ rim.q_base + T_init[:3, 3]
        d_map = T_init[:3, :3] @ rim.direction_base
        end = self._end
        if end is not None and end[1] == k - 1 and current.exists(E(end[0])):
            gap = float(d_map @ (q_map - np.asarray(current.atVector(E(end[0])))))
            if abs(gap) > est.pipe_end_gate_m:
                end = None
        else:
            end = None
        if end is None:
            end = (self._n_ends, k)
            self._n_ends += 1
            values.insert(E(end[0]), q_map)
        self._end = (end[0], k)
        factors.add(make_pipe_end_factor(X(k), E(end[0]), rim.q_base, rim.direction_base, rim.sigma_axial_m,
                                         est.pipe_end_sigma_cross_m))
        stamps[E(end[0])] = distance
