"""Bend landmarks: keyframes along one bend share one torus; a wall that is no torus adds nothing."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest
from pipeslam.factors.keys import B, Q, X

from pipeslam.estimation.bends import BendTracker

_C, _R, _NOISE = 0.177, 0.059, 5e-5


def _pose_on_arc(u: float) -> np.ndarray:
    """``T_map_base`` on the centreline at arc angle u of a bend centred on the map origin (normal +z)."""
    T = gtsam.Pose3(gtsam.Rot3.Rz(u + 0.5 * np.pi), np.array([_C * np.cos(u), _C * np.sin(u), 0.0]))
    return T.matrix()


def _ring_points(rng: np.random.Generator, T_map_base: np.ndarray, u0: float, n: int = 400) -> np.ndarray:
    """Wall points (n, 3) in the base frame of the torus between arc angles u0 + 0.3 and u0 + 0.5."""
    u = rng.uniform(u0 + 0.3, u0 + 0.5, n)
    v = rng.uniform(-np.pi, np.pi, n)
    rho = _C + _R * np.cos(v)
    q = np.column_stack([rho * np.cos(u), rho * np.sin(u), _R * np.sin(v)])
    T_inv = np.linalg.inv(T_map_base)
    return q @ T_inv[:3, :3].T + T_inv[:3, 3] + rng.normal(0.0, _NOISE, (n, 3))


def _track(tracker: BendTracker, rng: np.random.Generator, arcs: list[float]) -> tuple[
        gtsam.NonlinearFactorGraph, gtsam.Values, list[bool]]:
    graph, current = gtsam.NonlinearFactorGraph(), gtsam.Values()
    added = []
    axis = (np.zeros(3), np.array([1.0, 0.0, 0.0]), _R)  # the straight pipe before the bend
    for k, u0 in enumerate(arcs):
        T = _pose_on_arc(u0)
        pts = _ring_points(rng, T, u0)
        factors, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
        stamps: dict[int, float] = {}
        added.append(tracker.add(factors, values, stamps, current, k, T, pts, np.full(len(pts), _NOISE),
                                 _C * u0, axis if k == 0 else None))
        values.insert(X(k), gtsam.Pose3(T))
        graph.push_back(factors)
        current.insert(values)
    return graph, current, added


def test_keyframes_along_one_bend_share_its_torus_and_recover_its_radii() -> None:
    tracker = BendTracker(max_points=200, sigma_scale=1.0, max_misfit=1.5, jitter_m=0.0)
    graph, values, added = _track(tracker, np.random.default_rng(3), [0.0, 0.2, 0.4])
    assert added == [True, True, True]
    assert tracker.n_bends == 1
    assert graph.size() == 4  # the bend's gauge prior and one torus factor per keyframe
    for k in range(3):  # the poses known: the points alone fix the torus
        graph.add(gtsam.PriorFactorPose3(X(k), values.atPose3(X(k)), gtsam.noiseModel.Isotropic.Sigma(6, 1e-7)))
    result = gtsam.LevenbergMarquardtOptimizer(graph, values).optimize()
    np.testing.assert_allclose(result.atVector(Q(0)), [_C, _R], atol=2e-4)
    np.testing.assert_allclose(result.atPose3(B(0)).translation(), 0.0, atol=1e-3)


def test_a_wall_that_is_no_torus_adds_no_factor() -> None:
    rng = np.random.default_rng(4)
    tracker = BendTracker(max_points=200, sigma_scale=1.0, max_misfit=1.5, jitter_m=0.0)
    pts = _ring_points(rng, _pose_on_arc(0.0), 0.0)
    pts[::2] *= 1.1  # half the points 10% further out: two surfaces
    factors, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
    added = tracker.add(factors, values, {}, gtsam.Values(), 0, _pose_on_arc(0.0), pts, np.full(len(pts), _NOISE),
                        0.0, (np.zeros(3), np.array([1.0, 0.0, 0.0]), _R))
    assert not added
    assert factors.size() == 0 and values.size() == 0 and tracker.n_bends == 0


def _gentle_bend_points(rng: np.random.Generator, c: float, r: float, arc_m: float, noise: float,
                        n: int = 600) -> np.ndarray:
    """Wall points (n, 3) of a torus (bend radius c, pipe radius r) over ``arc_m`` of its centre
    circle from the tangent point, in a base frame there (x along the tangent, turning to −y)."""
    u = rng.uniform(0.0, arc_m / c, n)
    v = rng.uniform(-np.pi, np.pi, n)
    rho = c + r * np.cos(v)
    pts = np.column_stack([rho * np.sin(u), -c + rho * np.cos(u), r * np.sin(v)])
    return pts + rng.normal(0.0, noise, (n, 3))


@pytest.mark.parametrize(("claimed_sigma", "starts"), [(1e-4, False), (2e-5, True)])
def test_a_bend_starts_only_where_its_keyframe_shows_the_pipe_curving(claimed_sigma, starts) -> None:
    """A 1 m bend of a 100 mm pipe seen over 30 mm bows its centre circle by 0.11 mm: 1.1 point
    sigmas at σ = 0.1 mm (no bend: a lone landmark whose curvature no keyframe resolves, as a
    joint gave on a straight pipe), 5.6 at σ = 20 µm (a bend).  The torus fits either way."""
    rng = np.random.default_rng(11)
    pts = _gentle_bend_points(rng, 1.0, 0.1, 0.03, 2e-5)
    tracker = BendTracker(max_points=200, sigma_scale=1.0, max_misfit=1.5, jitter_m=0.0)
    factors, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
    added = tracker.add(factors, values, {}, gtsam.Values(), 0, np.eye(4), pts,
                        np.full(len(pts), claimed_sigma), 0.0, (np.zeros(3), np.array([1.0, 0.0, 0.0]), 0.1))
    assert added is starts
    assert tracker.n_bends == int(starts) and (factors.size() > 0) is starts
