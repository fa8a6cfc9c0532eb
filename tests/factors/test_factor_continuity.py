"""Joint and bend factors between pipe pieces, and the bend geometry helper."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest
from factor_checks import random_pose
from pipeslam.factors import (
    A,
    AxisFit,
    R,
    X,
    bend_geometry,
    make_axis_fit_factors,
    make_bend_factor,
    make_joint_between_factor,
    make_joint_factor,
)

from pipeslam.errors import EstimationError


def _hessian(factor, v: gtsam.Values) -> tuple[np.ndarray, float]:
    g = gtsam.NonlinearFactorGraph()
    g.add(factor)
    ordering = gtsam.Ordering()
    for k in (A(0), A(1)):
        ordering.push_back(k)
    H, _ = g.linearize(v).hessian(ordering)
    return H, 2.0 * g.error(v)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_joint_custom_matches_builtin_between(seed: int) -> None:
    """Same chi² and Hessian at a joint with small deflection/offset (any roll and axial gap)."""
    rng = np.random.default_rng(seed)
    T_1 = random_pose(rng)
    for small, rtol in [(0.0, 1e-9), (1e-3, 5e-3)]:
        rel = gtsam.Pose3(gtsam.Rot3.Rx(rng.uniform(-3, 3)), np.array([rng.uniform(0.5, 6), 0, 0]))
        rel = rel.compose(
            gtsam.Pose3.Expmap(np.r_[0, rng.normal(0, small, 2), 0, rng.normal(0, small, 2)])
        )
        v = gtsam.Values()
        v.insert(A(0), T_1)
        v.insert(A(1), T_1.compose(rel))
        H_c, chi2_c = _hessian(make_joint_factor(A(0), A(1), 0.02, 0.005), v)
        H_b, chi2_b = _hessian(make_joint_between_factor(A(0), A(1), 0.02, 0.005, v), v)
        assert chi2_c == pytest.approx(chi2_b, rel=rtol, abs=1e-12)
        np.testing.assert_allclose(H_c, H_b, rtol=0, atol=rtol * np.abs(H_b).max())


def _deflection_deg(sigma_deflection_rad: float, true_deg: float = 3.0) -> float:
    """Two axis fits seen from one fixed pose, 3° apart, tied by a joint factor."""
    g = gtsam.NonlinearFactorGraph()
    g.add(gtsam.PriorFactorPose3(X(0), gtsam.Pose3(), gtsam.noiseModel.Isotropic.Sigma(6, 1e-9)))
    th = np.radians(true_deg)
    joint = np.array([2.0, 0.0, 0.0])
    d_2 = np.array([np.cos(th), np.sin(th), 0.0])
    fits = [
        AxisFit(np.array([1.0, 0, 0]), np.array([1.0, 0, 0]), 0.3, np.radians(0.1), 1e-3, 1e-3),
        AxisFit(d_2, joint + d_2, 0.3, np.radians(0.1), 1e-3, 1e-3),
    ]
    v = gtsam.Values()
    v.insert(X(0), gtsam.Pose3())
    v.insert(A(0), gtsam.Pose3())
    v.insert(A(1), gtsam.Pose3(gtsam.Rot3(), joint))
    for j in range(2):
        v.insert(R(j), np.array([0.3]))
        g.add(
            gtsam.PriorFactorPose3(
                A(j),
                v.atPose3(A(j)),
                gtsam.noiseModel.Diagonal.Sigmas(np.array([1e-3, 1e3, 1e3, 1e-3, 1e3, 1e3])),
            )
        )  # gauge: roll and axial origin
    g.add(make_joint_factor(A(0), A(1), sigma_deflection_rad, 1e-3))
    for _ in range(3):  # refresh the built-in fits' free components
        graph = gtsam.NonlinearFactorGraph(g)
        for j, fit in enumerate(fits):
            for f in make_axis_fit_factors(X(0), A(j), R(j), fit, v):
                graph.add(f)
        v = gtsam.LevenbergMarquardtOptimizer(graph, v).optimize()
    d_a = v.atPose3(A(0)).rotation().matrix()[:, 0]
    d_b = v.atPose3(A(1)).rotation().matrix()[:, 0]
    return float(np.degrees(np.arccos(np.clip(d_a @ d_b, -1, 1))))


def test_weak_joint_lets_a_deflection_show() -> None:
    # Fits σ 0.1° per axis, joint σ 5°: the 3° deflection survives within 0.05°.
    assert _deflection_deg(np.radians(5.0)) == pytest.approx(3.0, abs=0.05)
    # A stiff joint (σ 0.01°) pulls it almost straight: the sigma is what decides.
    assert _deflection_deg(np.radians(0.01)) < 0.2


def _axes_with_offset(theta: float, h: float, seed: int) -> tuple[gtsam.Pose3, gtsam.Pose3]:
    """Two axes at angle theta whose lines are h apart along d1×d2, in a random map pose."""
    T = random_pose(np.random.default_rng(seed))
    A1 = T.compose(gtsam.Pose3(gtsam.Rot3(), np.array([-1.0, 0.0, 0.0])))
    A2 = T.compose(gtsam.Pose3(gtsam.Rot3.Rz(theta), np.array([0.7, 0.3, h])))
    return A1, A2


@pytest.mark.parametrize("theta_deg", [20.0, 45.0, 90.0])
def test_bend_error_is_line_distance_and_vanishes_for_parallel_axes(theta_deg: float) -> None:
    f = make_bend_factor(A(0), A(1), 0.01)
    A1, A2 = _axes_with_offset(np.radians(theta_deg), 0.05, 4)
    v = gtsam.Values()
    v.insert(A(0), A1)
    v.insert(A(1), A2)
    eps = np.sin(np.radians(1.0))
    s = np.sin(np.radians(theta_deg))
    assert f.unwhitenedError(v)[0] == pytest.approx(0.05 * s / np.hypot(s, eps), rel=1e-9)
    P1, P2 = _axes_with_offset(0.0, 0.05, 4)
    v.update(A(0), P1)
    v.update(A(1), P2)
    assert abs(f.unwhitenedError(v)[0]) < 1e-12


@pytest.mark.parametrize("seed", [5, 6])
def test_bend_geometry_of_a_circular_bend(seed: int) -> None:
    """A 1.5 m-radius, 30° arc between two straights, placed anywhere in the map."""
    T = random_pose(np.random.default_rng(seed))
    radius, theta = 1.5, np.radians(30.0)
    end_1 = np.zeros(3)  # straight 1 along x ends at the origin
    start_2 = radius * np.array([np.sin(theta), 1.0 - np.cos(theta), 0.0])  # arc turns left
    A1 = T.compose(gtsam.Pose3(gtsam.Rot3(), end_1 - np.array([4.0, 0, 0])))
    A2 = T.compose(gtsam.Pose3(gtsam.Rot3.Rz(theta), start_2))
    bend = bend_geometry(A1, A2, end1_axial_m=4.0, start2_axial_m=0.0)
    assert bend.angle_rad == pytest.approx(theta, abs=1e-12)
    assert bend.radius_m == pytest.approx(radius, rel=1e-9)
    assert bend.arc_length_m == pytest.approx(radius * theta, rel=1e-9)
    np.testing.assert_allclose(bend.tangent_lengths_m, radius * np.tan(theta / 2), rtol=1e-9)
    assert bend.line_distance_m < 1e-9
    apex = T.transformFrom(np.array([radius * np.tan(theta / 2), 0.0, 0.0]))
    np.testing.assert_allclose(bend.apex_map, apex, atol=1e-9)


def test_bend_geometry_rejects_parallel_and_overlapping_axes() -> None:
    with pytest.raises(EstimationError, match="bend axes are parallel within"):
        bend_geometry(gtsam.Pose3(), gtsam.Pose3(gtsam.Rot3(), np.array([3.0, 0.1, 0])), 1.0, 0.0)
    A2 = gtsam.Pose3(gtsam.Rot3.Rz(0.5), np.array([1.0, 0.0, 0.0]))
    with pytest.raises(EstimationError, match="bend straights run past their apex"):
        bend_geometry(gtsam.Pose3(), A2, 3.0, 0.0)


def test_bend_factor_makes_two_skew_axes_coplanar() -> None:
    """Two 40° axes 3 cm out of plane, each weakly held: the bend factor closes the gap
    and keeps the angle (the radius and angle are left free)."""
    A1, A2 = _axes_with_offset(np.radians(40.0), 0.03, 8)
    weak = gtsam.noiseModel.Diagonal.Sigmas(np.array([1e-3, 0.01, 0.01, 1e-3, 0.02, 0.02]))
    g = gtsam.NonlinearFactorGraph()
    g.add(gtsam.PriorFactorPose3(A(0), A1, weak))
    g.add(gtsam.PriorFactorPose3(A(1), A2, weak))
    g.add(make_bend_factor(A(0), A(1), 1e-4))
    v = gtsam.Values()
    v.insert(A(0), A1)
    v.insert(A(1), A2)
    result = gtsam.LevenbergMarquardtOptimizer(g, v).optimize()
    B1, B2 = result.atPose3(A(0)), result.atPose3(A(1))
    bend = bend_geometry(B1, B2, end1_axial_m=0.0, start2_axial_m=5.0)
    assert bend.line_distance_m < 1e-3
    assert np.degrees(bend.angle_rad) == pytest.approx(40.0, abs=0.5)
