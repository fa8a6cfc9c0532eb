"""ICP factor: full information kept, semi-definite information made factorisable."""

from __future__ import annotations

import logging

import gtsam
import numpy as np
import pytest
from factor_checks import random_pose
from pipeslam.factors import X, make_icp_factor, regularize_information

from pipeslam.errors import InputError


def _hessian_at_measurement(f, T_i: gtsam.Pose3, T_ij: gtsam.Pose3) -> np.ndarray:
    """At zero error ∂e/∂ξ_j = I, so the (j, j) Hessian block is the information itself."""
    v = gtsam.Values()
    v.insert(X(0), T_i)
    v.insert(X(1), T_i.compose(T_ij))
    g = gtsam.NonlinearFactorGraph()
    g.add(f)
    ordering = gtsam.Ordering()
    ordering.push_back(X(0))
    ordering.push_back(X(1))
    H, _ = g.linearize(v).hessian(ordering)
    return H[6:, 6:]


def _pipe_information(rng: np.random.Generator, weak: float) -> np.ndarray:
    """A full information with one direction (axial translation, roll) nearly unobserved."""
    Q, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    Q[:, 0] = np.array([0.3, 0, 0, 0.95, 0, 0]) / np.hypot(0.3, 0.95)
    Q, _ = np.linalg.qr(Q)
    return Q @ np.diag([weak, 1e2, 1e4, 1e4, 1e5, 1e6]) @ Q.T


def test_positive_definite_information_is_kept_exactly(caplog) -> None:
    rng = np.random.default_rng(61)
    info = _pipe_information(rng, 1e-3)
    T_i, T_ij = random_pose(rng), random_pose(rng)
    with caplog.at_level(logging.INFO, logger="pipeslam.factors.icp"):
        f = make_icp_factor(X(0), X(1), T_ij.matrix(), info)
    assert not caplog.records
    H = _hessian_at_measurement(f, T_i, T_ij)
    np.testing.assert_allclose(H, 0.5 * (info + info.T), rtol=1e-8, atol=1e-8)


def test_semidefinite_information_gets_the_smallest_floor(caplog) -> None:
    rng = np.random.default_rng(62)
    info = _pipe_information(rng, -1e-7)  # numerically semi-definite, one slightly negative
    info[0, 1] += 1e-9  # and slightly asymmetric
    fixed, floor = regularize_information(info)
    np.testing.assert_allclose(fixed, fixed.T)
    np.linalg.cholesky(fixed)
    assert 1e-7 <= floor < 1e-7 + 1e-3  # λ_min plus at most a few 1e-12·λ_max steps
    eig = np.linalg.eigvalsh(fixed)
    assert eig[0] < 1e-3 and eig[1] == pytest.approx(1e2, rel=1e-6)  # the weak stays weak
    with caplog.at_level(logging.INFO, logger="pipeslam.factors.icp"):
        f = make_icp_factor(X(0), X(1), random_pose(rng), info)
    assert "not positive definite; added" in caplog.text
    assert f.noiseModel().dim() == 6


def test_translation_first_information_is_reordered() -> None:
    rng = np.random.default_rng(63)
    info = np.diag([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])  # [tx ty tz rx ry rz]
    T_i, T_ij = random_pose(rng), random_pose(rng)
    f = make_icp_factor(X(0), X(1), T_ij, info, translation_first=True)
    H = _hessian_at_measurement(f, T_i, T_ij)
    np.testing.assert_allclose(np.diag(H), [4.0, 5.0, 6.0, 1.0, 2.0, 3.0], rtol=1e-9)


def test_bad_information_is_rejected() -> None:
    with pytest.raises(InputError, match=r"ICP information must be a finite 6x6 matrix"):
        make_icp_factor(X(0), X(1), gtsam.Pose3(), np.eye(3))
    with pytest.raises(InputError, match="ICP information has no positive eigenvalue"):
        make_icp_factor(X(0), X(1), gtsam.Pose3(), -np.eye(6))
    with pytest.raises(InputError, match=r"ICP T_i_j must be a 4x4 transform"):
        make_icp_factor(X(0), X(1), np.eye(3), np.eye(6))
