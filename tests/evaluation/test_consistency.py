"""NEES: SE(3) log against GTSAM, errors drawn from the reported covariances give χ²₆ statistics."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest
from eval_fixtures import make_truth, subsample

from pipeslam.errors import InputError
from pipeslam.evaluation import gauge_alignment, nees, nees_values, se3_log
from pipeslam.evaluation.consistency import DIRECTIONS, nees_by_direction
from pipeslam.types import Trajectory

N_POSES = 2000
# mean of N χ²₆ draws has standard deviation sqrt(2·6 / N); allow 4 of them
MEAN_TOL = 4.0 * np.sqrt(12.0 / N_POSES)


def random_covariances(rng: np.random.Generator, n: int) -> np.ndarray:
    """SPD (n, 6, 6): rotation σ ≈ 5 mrad, translation σ ≈ 1 cm, with correlations."""
    scale = np.array([5e-3, 5e-3, 5e-3, 1e-2, 1e-2, 1e-2])
    A = rng.normal(size=(n, 6, 6)) * 0.1 + np.eye(6)
    return np.einsum("i,nij,nkj,k->nik", scale, A, A, scale)


def perturbed(truth: Trajectory, cov: np.ndarray, rng: np.random.Generator) -> Trajectory:
    """Estimates ``T_est = T_true · Exp(−e)`` with ``e ~ N(0, cov)`` so that ``Log(T_est⁻¹ T_true) = e``."""
    e = np.einsum("nij,nj->ni", np.linalg.cholesky(cov), rng.normal(size=(len(truth), 6)))
    T_est = np.array([T @ gtsam.Pose3.Expmap(-ei).matrix() for T, ei in zip(truth.T_map_base, e, strict=True)])
    return Trajectory(t_ns=truth.t_ns.copy(), T_map_base=T_est, covariance=cov)


def test_se3_log_matches_gtsam_logmap() -> None:
    rng = np.random.default_rng(11)
    xi = np.vstack([rng.normal(size=(50, 6)) * [1.0, 1.0, 1.0, 2.0, 2.0, 2.0], rng.normal(size=(5, 6)) * 1e-6])
    T = np.array([gtsam.Pose3.Expmap(x).matrix() for x in xi])
    expected = np.array([gtsam.Pose3.Logmap(gtsam.Pose3(t)) for t in T])
    np.testing.assert_allclose(se3_log(T), expected, atol=1e-9)


def test_errors_drawn_from_the_covariances_give_mean_nees_six() -> None:
    rng = np.random.default_rng(5)
    truth = make_truth(duration_s=N_POSES / 100.0 - 0.01)
    cov = random_covariances(rng, len(truth))
    est = perturbed(truth, cov, rng)
    res = nees(est, truth)
    assert res["poses"] == N_POSES
    assert res["unaligned"]["mean_nees"] == pytest.approx(6.0, abs=MEAN_TOL)
    assert res["unaligned"]["ratio_to_dof"] == pytest.approx(1.0, abs=MEAN_TOL / 6)
    assert res["unaligned"]["fraction_within_95"] == pytest.approx(0.95, abs=4 * np.sqrt(0.95 * 0.05 / N_POSES))
    assert res["chi2_95"] == pytest.approx(12.5916, abs=1e-3)
    # aligning removes a little of the error, never adds to it much
    assert res["aligned"]["mean_nees"] == pytest.approx(6.0, abs=2 * MEAN_TOL)


def test_covariance_four_times_too_small_gives_mean_nees_24() -> None:
    rng = np.random.default_rng(6)
    truth = make_truth(duration_s=N_POSES / 100.0 - 0.01)
    cov = random_covariances(rng, len(truth))
    est = perturbed(truth, cov, rng)
    overconfident = Trajectory(t_ns=est.t_ns, T_map_base=est.T_map_base, covariance=cov / 4.0)
    res = nees(overconfident, truth)
    assert res["unaligned"]["mean_nees"] == pytest.approx(24.0, abs=4 * MEAN_TOL)
    assert res["unaligned"]["fraction_within_95"] < 0.5


def test_nees_uses_only_associated_poses() -> None:
    rng = np.random.default_rng(7)
    truth = make_truth(duration_s=4.0)
    est = subsample(truth, 10)
    cov = random_covariances(rng, len(est))
    est = perturbed(est, cov, rng)
    values = nees_values(est.T_map_base, truth.T_map_base[::10], cov)
    res = nees(est, truth)
    assert res["poses"] == len(est)
    assert res["unaligned"]["mean_nees"] == pytest.approx(float(np.mean(values)), rel=1e-12)


def test_missing_or_broken_covariance_raises() -> None:
    truth = make_truth(duration_s=1.0)
    with pytest.raises(InputError, match="has no covariances"):
        nees(truth, truth)
    cov = np.tile(np.eye(6), (len(truth), 1, 1))
    cov[3, 2, 2] = -1.0
    broken = Trajectory(t_ns=truth.t_ns, T_map_base=truth.T_map_base, covariance=cov)
    with pytest.raises(InputError, match="covariance of pose 3 is not positive definite"):
        nees(broken, truth)


def test_aligned_variant_forgives_only_a_global_offset_of_the_map() -> None:
    rng = np.random.default_rng(8)
    truth = make_truth(duration_s=N_POSES / 100.0 - 0.01)
    cov = random_covariances(rng, len(truth))
    est = perturbed(truth, cov, rng)
    offset = gtsam.Pose3.Expmap(np.array([0.0, 0.0, 0.02, 0.05, -0.03, 0.0])).matrix()  # yaw 20 mrad, 6 cm
    moved = Trajectory(t_ns=est.t_ns, T_map_base=offset @ est.T_map_base, covariance=cov)
    res = nees(moved, truth)
    assert res["unaligned"]["mean_nees"] > 5 * 6.0
    assert res["aligned"]["mean_nees"] == pytest.approx(6.0, abs=MEAN_TOL)
    np.testing.assert_allclose(np.array(res["aligned"]["T_align"]) @ offset, np.eye(4), atol=2e-3)


def test_gauge_alignment_is_a_minimum_of_the_summed_nees() -> None:
    rng = np.random.default_rng(9)
    truth = make_truth(duration_s=3.0)
    cov = random_covariances(rng, len(truth))
    est = perturbed(truth, cov, rng)
    A = gauge_alignment(est.T_map_base, truth.T_map_base, cov, np.eye(4))
    best = nees_values(A @ est.T_map_base, truth.T_map_base, cov).sum()
    for k in range(6):
        for sign in (-1.0, 1.0):
            step = gtsam.Pose3.Expmap(sign * 1e-4 * np.eye(6)[k]).matrix()
            assert nees_values(step @ A @ est.T_map_base, truth.T_map_base, cov).sum() > best


def test_non_finite_covariance_is_named() -> None:
    truth = make_truth(duration_s=1.0)
    cov = np.tile(np.eye(6), (len(truth), 1, 1))
    cov[7, 0, 1] = np.nan
    broken = Trajectory(t_ns=truth.t_ns, T_map_base=truth.T_map_base, covariance=cov)
    with pytest.raises(InputError, match="covariance of pose 7 is not finite"):
        nees(broken, truth)


def test_nees_by_direction_names_the_overconfident_direction() -> None:
    rng = np.random.default_rng(8)
    truth = make_truth(duration_s=N_POSES / 100.0 - 0.01)
    cov = random_covariances(rng, len(truth))
    est = perturbed(truth, cov, rng)
    shrink = np.ones(6)
    shrink[3] = 0.5  # the along σ claimed half the true one: that column averages 4, the others 1
    claimed = cov * np.outer(shrink, shrink)
    by_dir = nees_by_direction(est.T_map_base, truth.T_map_base, claimed).mean(axis=0)
    tol = 4.0 * np.sqrt(2.0 / N_POSES)  # a one-dof NEES has variance 2
    expected = np.array([1.0, 1.0, 1.0, 4.0, 1.0, 1.0])
    assert np.all(np.abs(by_dir - expected) <= tol * expected), by_dir
    res = nees(Trajectory(t_ns=est.t_ns, T_map_base=est.T_map_base, covariance=claimed), truth)
    assert list(res["unaligned"]["by_direction"]) == list(DIRECTIONS)
    assert res["unaligned"]["by_direction"]["along"] == pytest.approx(by_dir[3], rel=1e-12)
