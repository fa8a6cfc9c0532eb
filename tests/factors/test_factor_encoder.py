"""Encoder factor: closed-form error, agreement with the built-in Between, slip rejection."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest
from factor_checks import random_pose
from pipeslam.factors import (
    X,
    make_encoder_between_factor,
    make_encoder_factor,
    make_gyro_factor,
    make_icp_factor,
)

from pipeslam.errors import InputError

SIGMAS = np.array([0.005, 0.002, 0.003])


def test_error_is_displacement_in_first_frame_minus_measurement() -> None:
    rng = np.random.default_rng(21)
    T_i, T_j = random_pose(rng), random_pose(rng)
    v = gtsam.Values()
    v.insert(X(0), T_i)
    v.insert(X(1), T_j)
    R_i = T_i.rotation().matrix()
    expected = R_i.T @ (T_j.translation() - T_i.translation()) - np.array([0.7, 0, 0])
    f = make_encoder_factor(X(0), X(1), 0.7, SIGMAS)
    np.testing.assert_allclose(f.unwhitenedError(v), expected, atol=1e-12)
    g = make_encoder_factor(X(0), X(1), 0.0, SIGMAS, t_meas=[0.7, 0.0, 0.0])
    np.testing.assert_allclose(g.unwhitenedError(v), expected, atol=1e-12)


def test_bad_sigmas_and_translation_are_rejected() -> None:
    with pytest.raises(InputError, match=r"encoder sigmas_m must be a scalar or shape \(3,\)"):
        make_encoder_factor(X(0), X(1), 0.5, [0.01, 0.01])
    with pytest.raises(InputError, match="encoder sigmas_m must be finite positive"):
        make_encoder_factor(X(0), X(1), 0.5, [0.01, 0.0, 0.01])
    with pytest.raises(InputError, match=r"encoder t_meas must be a finite \(3,\)"):
        make_encoder_factor(X(0), X(1), 0.5, SIGMAS, t_meas=[1.0, np.nan, 0.0])


def _pair(seed: int, residual_m: float) -> tuple[gtsam.Values, np.ndarray, np.ndarray]:
    """Two poses, the gyro rotation equal to their true relative rotation, an encoder residual."""
    rng = np.random.default_rng(seed)
    T_i = random_pose(rng)
    rel = random_pose(rng, rot=0.2, trans=0.3)
    v = gtsam.Values()
    v.insert(X(0), T_i)
    v.insert(X(1), T_i.compose(rel))
    t_meas = rel.translation() + rng.normal(0.0, residual_m, 3)
    return v, rel.rotation().matrix(), t_meas


def _hessian(factors: list, v: gtsam.Values) -> tuple[np.ndarray, float]:
    g = gtsam.NonlinearFactorGraph()
    for f in factors:
        g.add(f)
    ordering = gtsam.Ordering()
    for k in (X(0), X(1)):
        ordering.push_back(k)
    H, _ = g.linearize(v).hessian(ordering)
    return H, 2.0 * g.error(v)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_custom_plus_gyro_equals_builtin_between(seed: int) -> None:
    """With zero rotation residual, the custom encoder + a gyro factor and the built-in
    Between give the same chi² exactly and the same Hessian to first order in the residual."""
    sig_rot = 0.004
    for residual, rtol in [(0.0, 1e-9), (0.005, 2e-2)]:
        v, dR, t_meas = _pair(seed, residual)
        custom = [
            make_encoder_factor(X(0), X(1), 0.0, SIGMAS, t_meas=t_meas, kernel="none"),
            make_gyro_factor(X(0), X(1), dR, sig_rot, v),
        ]
        builtin = [
            make_encoder_between_factor(
                X(0), X(1), 0.0, SIGMAS, dR, sig_rot, t_meas=t_meas, kernel="none"
            )
        ]
        H_c, chi2_c = _hessian(custom, v)
        H_b, chi2_b = _hessian(builtin, v)
        assert chi2_c == pytest.approx(chi2_b, rel=1e-9, abs=1e-12)
        np.testing.assert_allclose(H_c, H_b, rtol=0, atol=rtol * np.abs(H_b).max())


STEP_M, N_POSES, SLIP_M = 0.5, 12, 0.15
R0 = gtsam.Rot3.Ypr(0.3, 0.05, 0.02)
TRUTH = [gtsam.Pose3(R0, R0.matrix() @ np.array([STEP_M * k, 0.0, 0.0])) for k in range(N_POSES)]


def _slip_max_error(kernel: str, slip_m: float, seed: int) -> tuple[float, float]:
    """Straight run with ICP (σ_x 1 cm) and encoder (σ_x 5 mm) factors, one encoder slipped.

    Initialised by encoder dead reckoning (slip included).  Returns the largest
    position error (m) and the slipped factor's robust weight at the solution.
    """
    rng = np.random.default_rng(seed)
    g = gtsam.NonlinearFactorGraph()
    v = gtsam.Values()
    g.add(gtsam.PriorFactorPose3(X(0), TRUTH[0], gtsam.noiseModel.Isotropic.Sigma(6, 1e-4)))
    icp_sig = np.array([1e-3, 1e-3, 1e-3, 0.01, 1e-3, 1e-3])
    T, k_slip = TRUTH[0], N_POSES // 2
    for k in range(N_POSES - 1):
        rel = TRUTH[k].between(TRUTH[k + 1])
        d = rel.translation()[0] + rng.normal(0.0, 0.0025) + (slip_m if k == k_slip else 0.0)
        enc = make_encoder_factor(X(k), X(k + 1), d, SIGMAS, kernel=kernel)
        g.add(enc)
        if k == k_slip:
            slipped = enc
        noisy = rel.compose(gtsam.Pose3.Expmap(rng.normal(0.0, icp_sig)))
        g.add(make_icp_factor(X(k), X(k + 1), noisy, np.diag(icp_sig**-2.0)))
        v.insert(X(k), T)
        T = T.compose(gtsam.Pose3(gtsam.Rot3(), np.array([d, 0.0, 0.0])))
    v.insert(X(N_POSES - 1), T)
    result = gtsam.LevenbergMarquardtOptimizer(g, v).optimize()
    err = max(
        np.linalg.norm(result.atPose3(X(k)).translation() - TRUTH[k].translation())
        for k in range(N_POSES)
    )
    weight = 1.0
    if kernel != "none":
        noise = slipped.noiseModel()  # Robust: whiten() already reweights, so whiten by its base
        u = np.linalg.norm(noise.noise().whiten(slipped.unwhitenedError(result)))
        weight = noise.robust().weight(float(u))
    return float(err), float(weight)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_slip_is_down_weighted(seed: int) -> None:
    clean, _ = _slip_max_error("none", 0.0, seed)
    plain, _ = _slip_max_error("none", SLIP_M, seed)
    cauchy, w_cauchy = _slip_max_error("cauchy", SLIP_M, seed)
    huber, w_huber = _slip_max_error("huber", SLIP_M, seed)
    # Without a kernel the ICP/encoder compromise keeps most of the 15 cm.
    assert plain - clean > 0.08
    # Cauchy rejects the slip: at most 2 cm worse than the slip-free run, weight ~0.
    assert cauchy - clean < 0.02
    assert w_cauchy < 0.05
    # Huber bounds its pull: less than half the non-robust damage.
    assert huber - clean < 0.5 * (plain - clean)
    assert w_huber < 0.3
