"""Batch and online smoothing behind one interface.

Both take the graph as it grows, keyframe by keyframe (``add``), and can be
asked for the current estimate of any live variable (the front end needs
current poses to seed registration and to fill the free components of the
axis factors).  Both keep that running estimate with an
``IncrementalFixedLagSmoother`` whose window is a travelled distance
(``lag_m``), so each update costs the same whatever the mission's length.
They differ in what they report:

* :class:`OnlineSmoother` is what runs on the robot: a pose's estimate and
  covariance are taken just before it leaves the window, i.e. smoothed over
  ``lag_m`` of travel after it; so is a pipe piece's radius marginal
  (``R(j)``), so a piece the robot has left keeps its σ.
* :class:`BatchSmoother` also keeps every factor and, at :meth:`finish`,
  re-solves the whole mission by Gauss–Newton driven from Python
  (``graph.linearize(values).optimize()`` then ``values.retract(δ)``, with
  step halving if the error grows) from the running estimate, and computes
  every marginal from the full graph.  Measured on gtsam 4.3.0: gtsam's own
  LM optimiser hands each Python factor a copy of all values, so its cost
  grows with N² (37 s at 5000 poses), where this loop reached the same optimum
  in 1.2 s.

Variables are stamped with the distance travelled when they were last
constrained (not with time), so a robot standing still does not shrink the window.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field

import gtsam
import numpy as np
from numpy.typing import NDArray

from pipeslam.errors import EstimationError

__all__ = ["BatchSmoother", "OnlineSmoother", "SmootherResult", "gauss_newton", "make_smoother"]

log = logging.getLogger(__name__)

_MAX_ALTERNATIVE_ROUNDS = 3  # batch: rounds of alternative starts (one wheel slip undone per round)

Alternatives = Callable[[gtsam.Values], Iterable[tuple[str, gtsam.Values]]]
"""Labelled starts in other basins of the robust cost, given the solution (batch ``finish``)."""


@dataclass(slots=True)
class SmootherResult:
    """Final estimates and marginal covariances, by key."""

    poses: dict[int, NDArray[np.float64]]  # key -> T_map_base (4, 4)
    covariances: dict[int, NDArray[np.float64]]  # key -> tangent covariance
    values: gtsam.Values
    accepted: list[str] = field(default_factory=list)  # batch: the alternative starts kept


def _isam2_params(relinearize_skip: int) -> gtsam.ISAM2Params:
    """iSAM2 settings: relinearise any variable that moved more than 1e-3 (iSAM2's
    default 0.1 left a pipe radius 4 mm (31σ) off in a test; 1e-3 matches batch),
    QR factorisation."""
    params = gtsam.ISAM2Params()
    params.relinearizeSkip = relinearize_skip
    params.setRelinearizeThreshold(1e-3)
    # QR, not Cholesky: the pipe-axis gauge priors sit many orders of magnitude
    # below the wall's information, and Cholesky called the 1 km `long` mission
    # indeterminate at 137 m (piece a27); QR passes it at the same speed (29 ms
    # per keyframe over the first 3000 keyframes).
    params.setFactorization("QR")
    return params


def _wrap(err: RuntimeError, what: str) -> EstimationError:
    """One line: gtsam's own message runs over a dozen lines (what it is, then a user-guide link)."""
    text = " ".join(str(err).split())
    cut = text.find(" Thrown when")
    return EstimationError(
        f"{what}: {text if cut < 0 else text[:cut]} (a direction the data leaves unconstrained needs a factor)"
    )


def _is_pose(key: int) -> bool:
    return gtsam.Symbol(key).chr() == ord("x")


def _is_reported(key: int) -> bool:
    """Poses and pipe-piece radii: their estimate or marginal is kept when they leave the window."""
    return gtsam.Symbol(key).chr() in (ord("x"), ord("r"))


def gauss_newton(
    graph: gtsam.NonlinearFactorGraph, values: gtsam.Values, max_iterations: int = 20, tol: float = 1e-6
) -> gtsam.Values:
    """Gauss–Newton from ``values``; a step that raises the error is halved (at most 8 times).

    Stops when the relative decrease of the error is below ``tol`` or after
    ``max_iterations``.  Robust noise models are re-weighted at every
    linearisation (iteratively reweighted least squares).
    """
    error = graph.error(values)
    for _ in range(max_iterations):
        delta = graph.linearize(values).optimize()
        step = 1.0
        for _ in range(8):
            trial = values.retract(delta if step == 1.0 else delta.scale(step))
            trial_error = graph.error(trial)
            if trial_error <= error:
                break
            step *= 0.5
        else:
            return values
        decrease = (error - trial_error) / max(error, 1e-300)
        values, error = trial, trial_error
        if decrease < tol:
            break
    return values


class OnlineSmoother:
    """Fixed-lag iSAM2 over the last ``lag_m`` metres of travel."""

    mode = "online"

    def __init__(self, lag_m: float, relinearize_skip: int = 1, track_covariance: bool = True):
        if lag_m <= 0:
            raise EstimationError(f"online lag must be positive, got {lag_m} m")
        self._lag_m = lag_m
        self._smoother = gtsam.IncrementalFixedLagSmoother(lag_m, _isam2_params(relinearize_skip))
        self._track_covariance = track_covariance
        self._stamp: dict[int, float] = {}  # reported keys still in the window -> last stamp
        self._final_pose: dict[int, NDArray[np.float64]] = {}
        self._final_cov: dict[int, NDArray[np.float64]] = {}
        self._estimate = gtsam.Values()
        self.history = gtsam.Values()  # last estimate of every variable ever seen
        self._now = 0.0

    def add(self, factors: gtsam.NonlinearFactorGraph, initial: gtsam.Values, stamps: Mapping[int, float]) -> None:
        timestamps = gtsam.FixedLagSmootherKeyTimestampMap()
        for key, stamp in stamps.items():
            timestamps.insert((key, float(stamp)))
        for key, stamp in stamps.items():
            if _is_reported(key):
                self._stamp[key] = float(stamp)
        if stamps:
            self._now = max(self._now, *stamps.values())
        self._finalise(lambda s: s < self._now - 0.95 * self._lag_m)
        try:
            self._smoother.update(factors, initial, timestamps)
        except RuntimeError as err:
            raise _wrap(err, "smoother update") from err
        try:
            self._estimate = self._smoother.calculateEstimate()
        except RuntimeError as err:
            raise _wrap(err, "smoother estimate") from err
        self.history.insert_or_assign(self._estimate)

    def _finalise(self, leaving: Callable[[float], bool]) -> None:
        """Keep each leaving pose's estimate, and each leaving pose's and radius's marginal covariance."""
        for key, stamp in list(self._stamp.items()):
            if leaving(stamp) and self._estimate.exists(key):
                if _is_pose(key):
                    self._final_pose[key] = self._estimate.atPose3(key).matrix()
                if self._track_covariance:
                    try:
                        self._final_cov[key] = np.asarray(self._smoother.marginalCovariance(key))
                    except RuntimeError as err:
                        raise _wrap(err, "online marginal covariance") from err
                del self._stamp[key]

    def current(self) -> gtsam.Values:
        return self._estimate

    def finish(
        self,
        pose_keys: list[int],
        extra_keys: Iterable[int] = (),
        alternatives: Alternatives | None = None,
    ) -> SmootherResult:
        """The poses as they left the window; ``alternatives`` is ignored (what left cannot be re-solved)."""
        self._finalise(lambda s: True)
        for key in extra_keys:
            if key not in self._final_cov and self._estimate.exists(key):
                self._final_cov[key] = np.asarray(self._smoother.marginalCovariance(key))
        missing = [k for k in pose_keys if k not in self._final_pose]
        if missing:
            raise EstimationError(f"online smoother lost {len(missing)} poses before reporting them")
        keys = [*pose_keys, *extra_keys]
        return SmootherResult(
            poses={k: self._final_pose[k] for k in pose_keys},
            covariances={k: self._final_cov[k] for k in keys if k in self._final_cov},
            values=self.history,
        )


class BatchSmoother:
    """Whole-mission smoothing: a running fixed-lag estimate, then Gauss–Newton on everything."""

    mode = "batch"

    def __init__(self, lag_m: float, relinearize_skip: int = 1):
        self._running = OnlineSmoother(lag_m, relinearize_skip, track_covariance=False)
        self._graph = gtsam.NonlinearFactorGraph()

    def add(self, factors: gtsam.NonlinearFactorGraph, initial: gtsam.Values, stamps: Mapping[int, float]) -> None:
        self._graph.push_back(factors)
        self._running.add(factors, initial, stamps)

    def current(self) -> gtsam.Values:
        return self._running.current()

    def finish(
        self,
        pose_keys: list[int],
        extra_keys: Iterable[int] = (),
        alternatives: Alternatives | None = None,
    ) -> SmootherResult:
        """Gauss–Newton on the whole graph, then from each of ``alternatives(solution)``'s starts.

        ``alternatives`` (e.g. :func:`pipeslam.estimation.slip_hypotheses.slip_starts`)
        gives labelled starts in other basins of the robust cost; the solution of
        lowest total cost is kept, and asked for alternatives again (at most
        :data:`_MAX_ALTERNATIVE_ROUNDS` times). The labels of the starts kept are in
        :attr:`SmootherResult.accepted`.
        """
        values = gtsam.Values(self._running.history)
        accepted: list[str] = []
        try:
            values = gauss_newton(self._graph, values)
            if alternatives is not None:
                values, accepted = self._lowest_cost(values, alternatives)
            marginals = gtsam.Marginals(self._graph, values)
            covariances = {
                k: np.asarray(marginals.marginalCovariance(k)) for k in [*pose_keys, *extra_keys] if values.exists(k)
            }
        except RuntimeError as err:
            raise _wrap(err, "batch optimisation") from err
        poses = {k: values.atPose3(k).matrix() for k in pose_keys}
        return SmootherResult(poses=poses, covariances=covariances, values=values, accepted=accepted)

    def _lowest_cost(self, values: gtsam.Values, alternatives: Alternatives) -> tuple[gtsam.Values, list[str]]:
        """The solution of lowest total robust cost over ``values`` and the solves from its alternatives, repeated."""
        accepted: list[str] = []
        for _ in range(_MAX_ALTERNATIVE_ROUNDS):
            best, best_error, label = values, self._graph.error(values), None
            for name, start in alternatives(values):
                trial = gauss_newton(self._graph, start)
                trial_error = self._graph.error(trial)
                if trial_error < best_error:
                    best, best_error, label = trial, trial_error, name
            if label is None:
                break
            log.info("batch: %s", label)
            values = best
            accepted.append(label)
        return values, accepted


def make_smoother(mode: str, lag_m: float) -> BatchSmoother | OnlineSmoother:
    """The smoother for ``--mode batch`` or ``--mode online``."""
    if mode == "batch":
        return BatchSmoother(lag_m)
    if mode == "online":
        return OnlineSmoother(lag_m)
    raise EstimationError(f"unknown mode {mode!r}: expected batch or online")
