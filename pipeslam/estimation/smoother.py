"""Batch and online smoothing behind one interface.

Both take the graph as it grows, keyframe by keyframe (``add``), and can be
asked for the current estimate of any live variable.  They differ in what
they do with it:

* :class:`BatchSmoother` keeps every factor.  While the mission streams in it
  keeps a running iSAM2 estimate (the front end needs current poses to seed
  registration); at :meth:`finish` it re-solves the whole graph with
  Levenberg–Marquardt from that estimate and computes every pose's marginal
  covariance from the full graph.
* :class:`OnlineSmoother` is what runs on the robot: an
  ``IncrementalFixedLagSmoother`` whose window is a travelled distance
  (``lag_m``), so each update costs the same whatever the mission's length.
  A pose's reported estimate and covariance are taken just before it leaves
  the window, i.e. smoothed over ``lag_m`` of travel after it.

Variables are stamped with the distance travelled when they were last
constrained (not with time), so a robot standing still does not shrink the window.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass

import gtsam
import numpy as np
from numpy.typing import NDArray

from pipeslam.errors import EstimationError

__all__ = ["BatchSmoother", "OnlineSmoother", "SmootherResult", "make_smoother"]

log = logging.getLogger(__name__)


@dataclass(slots=True)
class SmootherResult:
    """Final pose estimates and marginal covariances, by key."""

    poses: dict[int, NDArray[np.float64]]  # key -> T_map_base (4, 4)
    covariances: dict[int, NDArray[np.float64]]  # key -> (6, 6), tangent [rx ry rz tx ty tz]
    values: gtsam.Values


def _isam2_params(relinearize_skip: int) -> gtsam.ISAM2Params:
    """iSAM2 settings: relinearise any variable that moved more than 1e-3 (iSAM2's
    default 0.1 left a pipe radius 4 mm (31σ) off in a test; 1e-3 matches batch)."""
    params = gtsam.ISAM2Params()
    params.relinearizeSkip = relinearize_skip
    params.setRelinearizeThreshold(1e-3)
    return params


def _wrap(err: RuntimeError, what: str) -> EstimationError:
    return EstimationError(f"{what}: {err} (a direction the data leaves unconstrained needs a factor)")


class BatchSmoother:
    """Whole-mission smoothing: running iSAM2 estimate, final LM and full marginals."""

    mode = "batch"

    def __init__(self, relinearize_skip: int = 1):
        params = _isam2_params(relinearize_skip)
        self._isam = gtsam.ISAM2(params)
        self._graph = gtsam.NonlinearFactorGraph()
        self._initial = gtsam.Values()
        self._estimate = gtsam.Values()

    def add(self, factors: gtsam.NonlinearFactorGraph, initial: gtsam.Values, stamps: Mapping[int, float]) -> None:
        self._graph.push_back(factors)
        self._initial.insert(initial)
        try:
            self._isam.update(factors, initial)
        except RuntimeError as err:
            raise _wrap(err, "iSAM2 update") from err
        self._estimate = self._isam.calculateEstimate()

    def current(self) -> gtsam.Values:
        return self._estimate

    def finish(self, pose_keys: list[int], extra_keys: list[int] = ()) -> SmootherResult:  # type: ignore[assignment]
        params = gtsam.LevenbergMarquardtParams()
        params.setMaxIterations(50)
        params.setRelativeErrorTol(1e-7)
        try:
            values = gtsam.LevenbergMarquardtOptimizer(self._graph, self._estimate, params).optimize()
            marginals = gtsam.Marginals(self._graph, values)
            covariances = {
                k: np.asarray(marginals.marginalCovariance(k)) for k in [*pose_keys, *extra_keys] if values.exists(k)
            }
        except RuntimeError as err:
            raise _wrap(err, "batch optimisation") from err
        poses = {k: values.atPose3(k).matrix() for k in pose_keys}
        return SmootherResult(poses=poses, covariances=covariances, values=values)


class OnlineSmoother:
    """Fixed-lag iSAM2 over the last ``lag_m`` metres of travel."""

    mode = "online"

    def __init__(self, lag_m: float, relinearize_skip: int = 1):
        if lag_m <= 0:
            raise EstimationError(f"online lag must be positive, got {lag_m} m")
        params = _isam2_params(relinearize_skip)
        self._lag_m = lag_m
        self._smoother = gtsam.IncrementalFixedLagSmoother(lag_m, params)
        self._pose_stamp: dict[int, float] = {}
        self._final_pose: dict[int, NDArray[np.float64]] = {}
        self._final_cov: dict[int, NDArray[np.float64]] = {}
        self._estimate = gtsam.Values()
        self._now = 0.0

    def add(self, factors: gtsam.NonlinearFactorGraph, initial: gtsam.Values, stamps: Mapping[int, float]) -> None:
        timestamps = gtsam.FixedLagSmootherKeyTimestampMap()
        for key, stamp in stamps.items():
            timestamps.insert((key, float(stamp)))
        for key in initial.keys():
            if gtsam.Symbol(key).chr() == ord("x"):
                self._pose_stamp[key] = float(stamps[key])
        self._now = max(self._now, *stamps.values()) if stamps else self._now
        # finalise poses that will leave the window in this update
        self._finalise(lambda s: s < self._now - 0.95 * self._lag_m)
        try:
            self._smoother.update(factors, initial, timestamps)
        except RuntimeError as err:
            raise _wrap(err, "online update") from err
        self._estimate = self._smoother.calculateEstimate()

    def _finalise(self, leaving) -> None:  # noqa: ANN001 - a predicate on stamps
        for key, stamp in list(self._pose_stamp.items()):
            if leaving(stamp) and self._estimate.exists(key):
                self._final_pose[key] = self._estimate.atPose3(key).matrix()
                try:
                    self._final_cov[key] = np.asarray(self._smoother.marginalCovariance(key))
                except RuntimeError as err:
                    raise _wrap(err, "online marginal covariance") from err
                del self._pose_stamp[key]

    def current(self) -> gtsam.Values:
        return self._estimate

    def finish(self, pose_keys: list[int], extra_keys: list[int] = ()) -> SmootherResult:  # type: ignore[assignment]
        self._finalise(lambda s: True)
        for key in extra_keys:
            if self._estimate.exists(key):
                self._final_cov[key] = np.asarray(self._smoother.marginalCovariance(key))
        missing = [k for k in pose_keys if k not in self._final_pose]
        if missing:
            raise EstimationError(f"online smoother lost {len(missing)} poses before reporting them")
        return SmootherResult(
            poses={k: self._final_pose[k] for k in pose_keys},
            covariances={k: self._final_cov[k] for k in [*pose_keys, *extra_keys] if k in self._final_cov},
            values=self._estimate,
        )


def make_smoother(mode: str, lag_m: float) -> BatchSmoother | OnlineSmoother:
    """The smoother for ``--mode batch`` or ``--mode online``."""
    if mode == "batch":
        return BatchSmoother()
    if mode == "online":
        return OnlineSmoother(lag_m)
    raise EstimationError(f"unknown mode {mode!r}: expected batch or online")
