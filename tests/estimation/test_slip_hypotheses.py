"""The batch slip test: a slip the solve kept is found by the links that cross it; look-alike links are not."""

from __future__ import annotations

import gtsam
import numpy as np
from pipeslam.factors.axial import make_axial_shift_factor
from pipeslam.factors.keys import C, X
from pipeslam.factors.wheel_calibration import (
    make_calibrated_encoder_factor,
    make_calibration_prior,
)

from pipeslam.estimation.slip_hypotheses import AxialLinkRecord, labelled_slip_starts, slip_starts
from pipeslam.estimation.smoother import gauss_newton

STEP, N, SLIP_AT, SLIP_M = 0.1, 30, 15, 0.15
AXIS = np.array([1.0, 0.0, 0.0])
LINK_SIGMA = 2e-3


def _chain(links: list[tuple[int, int, float]]):
    """Poses along x started from an encoder that counted SLIP_M extra on step SLIP_AT, and the given links."""
    truth = STEP * np.arange(N)
    wheel = np.full(N - 1, STEP)
    wheel[SLIP_AT - 1] += SLIP_M
    dead = np.r_[0.0, np.cumsum(wheel)]
    graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
    loose = gtsam.noiseModel.Diagonal.Sigmas(np.r_[np.full(3, 1e-4), np.full(3, 10.0)])  # attitude known
    graph.add(gtsam.PriorFactorPose3(X(0), gtsam.Pose3(), gtsam.noiseModel.Isotropic.Sigma(6, 1e-4)))
    graph.add(make_calibration_prior(C(0), 0.01, np.radians(1.0)))
    values.insert(C(0), np.array([1.0, 0.0, 0.0]))
    for k in range(N):
        T = np.eye(4)
        T[0, 3] = dead[k]
        values.insert(X(k), gtsam.Pose3(T))
        graph.add(gtsam.PriorFactorPose3(X(k), gtsam.Pose3(T), loose))
        if k:
            graph.add(make_calibrated_encoder_factor(X(k - 1), X(k), C(0), [wheel[k - 1], 0, 0], [6e-4, 2e-3, 2e-3]))
    records = []
    for j, k, error in links:
        f = make_axial_shift_factor(X(j), X(k), AXIS, truth[k] - truth[j] + error, LINK_SIGMA, kernel="cauchy",
                                    kernel_width=3.0)
        graph.add(f)
        records.append(AxialLinkRecord(j, k, f, LINK_SIGMA, AXIS))
    return graph, values, records, truth


def _x(values: gtsam.Values) -> np.ndarray:
    return np.array([values.atPose3(X(k)).translation()[0] for k in range(N)])


def _best(graph, values, records):
    """What BatchSmoother.finish keeps: the lowest robust cost over the solve and its slip starts."""
    solved = gauss_newton(graph, values)
    candidates = [("solve", solved)] + [(label, gauss_newton(graph, start))
                                        for label, start in labelled_slip_starts(solved, records, N)]
    return solved, min(candidates, key=lambda c: graph.error(c[1]))


def test_a_slip_seen_by_the_links_of_two_keyframes_is_undone() -> None:
    # links only where the pipe shows features: two keyframes just after the slip see back across it
    links = [(j, k, 0.0) for k in (SLIP_AT + 2, SLIP_AT + 3) for j in (SLIP_AT - 4, SLIP_AT - 3, SLIP_AT - 1)]
    graph, values, records, truth = _chain(links)
    solved, (label, best) = _best(graph, values, records)
    assert np.min(_x(solved)[SLIP_AT:] - truth[SLIP_AT:]) > 0.04  # the solve kept it (a part in the scale)
    assert label.startswith("a wheel slip of +1")  # 13-15 cm: the solve had put a part into the scale
    # where in 15-17 the wheels slipped no link tells (those poses see nothing); before and after, right
    seen = np.r_[0:SLIP_AT, SLIP_AT + 2:N]
    assert np.max(np.abs(_x(best) - truth)[seen]) < 2e-3


def _shifts_cm(links: list[tuple[int, int, float]]) -> set[float]:
    graph, values, records, _ = _chain(links)
    return {round(start.shift_m * 100, 0) for start in slip_starts(gauss_newton(graph, values), records, N)}


def test_look_alike_links_of_one_keyframe_start_nothing() -> None:
    """Three links from one keyframe agree and are 12 cm wrong (a feature matched to its look-alike):
    only the real 15 cm slip, which every keyframe after it sees, is offered."""
    good = [(k - 6, k, 0.0) for k in range(6, N)]
    wrong = [(j, 22, 0.12) for j in (14, 15, 17)]
    assert _shifts_cm(good + wrong) == {15.0}


def test_a_group_outvoted_by_the_links_across_the_same_step_starts_nothing() -> None:
    """Two keyframes' links agree on 9 cm, but most links across those steps agree with the encoder."""
    good = [(k - d, k, 0.0) for k in range(8, N) for d in (5, 7)]
    wrong = [(j, k, 0.09) for k in (21, 22) for j in (16, 17)]
    assert _shifts_cm(good + wrong) == {15.0}
