"""Covariance consistency: the normalised estimation error squared (NEES) of each pose.

For a pose estimate ``T_est`` with covariance ``P`` of a right perturbation
``T_true = T_est · Exp(e)`` (GTSAM's tangent order ``[rx ry rz tx ty tz]``,
so ``e`` lives in the base frame), the error is
``e = Log(T_est⁻¹ · T_true)`` and ``NEES = eᵀ P⁻¹ e``.  A consistent
estimator gives NEES ~ χ²₆: mean 6, and 95 % of the poses below
``χ²₆(0.95) ≈ 12.59``.  A covariance ``k`` times too small gives a mean of ``6k``.

The aligned variant first moves the whole estimate by the rigid transform
``A`` (truth map ← estimated map) that minimises ``Σᵢ NEESᵢ`` — the
maximum-likelihood gauge, so that a global offset of the map frame is
forgiven but nothing else.

Per direction (:func:`nees_by_direction`), ``eᵢ² / Pᵢᵢ`` of each tangent
component is a one-degree-of-freedom NEES (mean 1 when consistent): it says
which of roll, pitch, yaw, along (base x), lateral (base y) or vertical
(base z) carries a dishonest σ, where the full NEES only says that one does.  Gauss–Newton from the positions' Umeyama fit:
with ``T'ᵢ = Exp(η) A T_est,i``, ``eᵢ(η) ≈ eᵢ − Bᵢ η`` where
``Bᵢ = Ad(T_true,i⁻¹)`` (first order, the right Jacobian of ``eᵢ`` taken as I),
so ``η = (Σ Bᵢᵀ Pᵢ⁻¹ Bᵢ)⁻¹ Σ Bᵢᵀ Pᵢ⁻¹ eᵢ``.  A plain position fit would be
the wrong gauge here: its rotation error, tiny for positions, can be large
against tight rotation covariances.
"""

from __future__ import annotations

from typing import Any

import gtsam
import numpy as np
from numpy.typing import NDArray
from scipy.stats import chi2

from pipeslam.errors import InputError
from pipeslam.evaluation.association import associate
from pipeslam.evaluation.trajectory import align_se3
from pipeslam.geometry import invert, skew, so3_log
from pipeslam.types import Trajectory

__all__ = ["DIRECTIONS", "adjoint", "gauge_alignment", "nees", "nees_by_direction", "nees_values", "se3_log"]

FloatArray = NDArray[np.float64]
DOF = 6
CONFIDENCE = 0.95
GAUGE_ITERATIONS = 20
GAUGE_STEP_TOL = 1e-12
DIRECTIONS = ("roll", "pitch", "yaw", "along", "lateral", "vertical")  # base-frame [rx ry rz tx ty tz]


def se3_log(T: FloatArray) -> FloatArray:
    """SE(3) logarithm ``[ω, v]`` (N, 6) of transforms (N, 4, 4), GTSAM's ``Pose3.Logmap``.

    ``ω = Log(R)``; ``v = V(ω)⁻¹ t`` with
    ``V⁻¹ = I − ½[ω]× + (1/θ²)(1 − θ sin θ / (2(1 − cos θ)))[ω]×²``, θ = |ω|
    (series ``1/12 + θ²/720`` for the last coefficient near θ = 0).
    """
    omega = so3_log(T[:, :3, :3]).reshape(-1, 3)
    theta = np.linalg.norm(omega, axis=1)
    small = theta < 1e-4
    th = np.where(small, 1.0, theta)
    coef = np.where(
        small,
        1.0 / 12.0 + theta**2 / 720.0,
        (1.0 - th * np.sin(th) / (2.0 * (1.0 - np.cos(th)))) / th**2,
    )
    W = skew(omega)
    V_inv = np.eye(3) - 0.5 * W + coef[:, None, None] * (W @ W)
    v = np.einsum("nij,nj->ni", V_inv, T[:, :3, 3])
    return np.hstack([omega, v])


def adjoint(T: FloatArray) -> FloatArray:
    """Adjoint (N, 6, 6) of transforms (N, 4, 4) in the ``[ω, v]`` order: ``[[R, 0], [[t]× R, R]]``."""
    R, t = T[:, :3, :3], T[:, :3, 3]
    Ad = np.zeros((T.shape[0], 6, 6))
    Ad[:, :3, :3] = R
    Ad[:, 3:, 3:] = R
    Ad[:, 3:, :3] = skew(t) @ R
    return Ad


def gauge_alignment(
    T_est: FloatArray, T_true: FloatArray, cov: FloatArray, T_init: FloatArray
) -> FloatArray:
    """Rigid ``A`` (4, 4) minimising ``Σᵢ NEES(A · T_est,i)``; Gauss–Newton from ``T_init``.

    ``T_est``, ``T_true`` (N, 4, 4) ``T_map_base``; ``cov`` (N, 6, 6) as in
    :func:`nees_values`.  See the module docstring for the step.
    """
    info = np.linalg.inv(0.5 * (cov + np.swapaxes(cov, -1, -2)))
    B = adjoint(invert(T_true))
    H = np.einsum("nki,nkl,nlj->ij", B, info, B)
    A = np.asarray(T_init, dtype=float)
    for _ in range(GAUGE_ITERATIONS):
        e = se3_log(invert(A @ T_est) @ T_true)
        eta = np.linalg.solve(H, np.einsum("nki,nkl,nl->i", B, info, e))
        A = gtsam.Pose3.Expmap(eta).matrix() @ A
        if np.linalg.norm(eta) < GAUGE_STEP_TOL:
            break
    return A


def nees_values(T_est: FloatArray, T_true: FloatArray, cov: FloatArray) -> FloatArray:
    """NEES (N,) of estimates ``T_est`` (N, 4, 4) with covariances ``cov`` (N, 6, 6) against ``T_true``.

    Raises
    ------
    InputError
        When a covariance is not symmetric positive definite.
    """
    e = se3_log(invert(T_est) @ T_true)
    y = np.linalg.solve(_cholesky(cov), e[:, :, None])[:, :, 0]
    return np.sum(y**2, axis=1)


def nees_by_direction(T_est: FloatArray, T_true: FloatArray, cov: FloatArray) -> FloatArray:
    """One-dof NEES (N, 6) of each tangent component: ``e_c² / P_cc`` with ``e = Log(T_est⁻¹ T_true)``.

    ``T_est``, ``T_true`` (N, 4, 4) ``T_map_base``; ``cov`` (N, 6, 6) in the
    base-frame order ``[rx ry rz tx ty tz]`` (:data:`DIRECTIONS`).  Each
    column averages 1 for a consistent estimate; ``k`` for a variance ``k``
    times too small in that direction.  The columns need not sum to the full
    NEES: that one also weighs the correlations.

    Raises
    ------
    InputError
        When a covariance is not symmetric positive definite.
    """
    _cholesky(cov)
    e = se3_log(invert(T_est) @ T_true)
    return np.asarray(e**2 / np.einsum("nii->ni", cov), dtype=float)


def _cholesky(cov: FloatArray) -> FloatArray:
    """Lower Cholesky factors (N, 6, 6) of the symmetrised covariances; InputError naming the first bad one."""
    finite = np.all(np.isfinite(cov), axis=(1, 2))
    if not np.all(finite):
        raise InputError(f"covariance of pose {int(np.argmin(finite))} is not finite")
    sym = 0.5 * (cov + np.swapaxes(cov, -1, -2))
    try:
        return np.asarray(np.linalg.cholesky(sym), dtype=float)
    except np.linalg.LinAlgError as err:
        bad = int(np.argmax(np.linalg.eigvalsh(sym).min(axis=1) <= 0))
        raise InputError(f"covariance of pose {bad} is not positive definite") from err


def _summary(values: FloatArray, bound: float) -> dict[str, Any]:
    mean = float(np.mean(values))
    return {
        "mean_nees": mean,
        "ratio_to_dof": mean / DOF,
        "median_nees": float(np.median(values)),
        "fraction_within_95": float(np.mean(values <= bound)),
    }


def nees(est: Trajectory, truth: Trajectory, *, max_dt_s: float = 0.01) -> dict[str, Any]:
    """NEES of the estimated poses with covariances, unaligned and SE(3)-aligned.

    Parameters
    ----------
    est
        ``T_map_base`` with ``covariance`` (N, 6, 6), tangent ``[rx ry rz tx ty tz]``
        of a right perturbation.
    truth
        True ``T_map_base``.  The map frame is defined (origin at the first
        pose, z up, first yaw 0), so the unaligned NEES is the one that
        counts; the aligned variant first moves the estimate by the rigid
        transform of :func:`gauge_alignment` (left-multiplied, so the
        base-frame covariances are unchanged).
    max_dt_s
        Stamp tolerance of the association, seconds.

    Returns
    -------
    dict
        ``poses``, ``dof`` (6), ``chi2_95`` (the bound), and ``unaligned`` /
        ``aligned`` each with ``mean_nees``, ``ratio_to_dof``, ``median_nees``
        and ``fraction_within_95``; ``unaligned`` also ``by_direction``, the
        mean one-dof NEES per :data:`DIRECTIONS` name (:func:`nees_by_direction`).

    Raises
    ------
    InputError
        When ``est`` has no covariance, a covariance is not positive definite
        or no poses associate.
    """
    if est.covariance is None:
        raise InputError("the estimated trajectory has no covariances")
    _cholesky(est.covariance)  # name a bad covariance by its index in ``est``
    assoc = associate(est, truth, max_dt_s=max_dt_s)
    T_est = est.T_map_base[assoc.idx_est]
    T_true = truth.T_map_base[assoc.idx_truth]
    cov = est.covariance[assoc.idx_est]
    values = nees_values(T_est, T_true, cov)
    by_direction = nees_by_direction(T_est, T_true, cov).mean(axis=0)
    T_init, _ = align_se3(assoc.evo_est, assoc.evo_truth)
    T_align = gauge_alignment(T_est, T_true, cov, T_init)
    bound = float(chi2.ppf(CONFIDENCE, DOF))
    aligned = _summary(nees_values(T_align @ T_est, T_true, cov), bound)
    aligned.update(alignment="min Σ NEES (rigid)", T_align=T_align.tolist())
    return {
        "poses": len(assoc),
        "dof": DOF,
        "chi2_95": bound,
        "unaligned": _summary(values, bound)
        | {"by_direction": dict(zip(DIRECTIONS, map(float, by_direction), strict=True))},
        "aligned": aligned,
    }
