"""The result of a pipe ICP and its information matrix (maths: :mod:`pipeslam.frontend.registration`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pipeslam.errors import EstimationError
from pipeslam.frontend.icp_terms import _check_weight, _Matches, _normal_equations, _Surfaces
from pipeslam.frontend.lidar_points import transform

__all__ = ["Registration"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class Registration:
    """The result of one point-to-plane ICP.

    ``T_target_source`` (4, 4) maps source points into the target frame;
    ``information`` (6, 6) in ``[rx ry rz tx ty tz]`` for ``T · Exp(δ)``;
    ``eigenvalues`` (6,) ascending and ``eigenvectors`` (6, 6) (column ``k``
    belongs to ``eigenvalues[k]``) of ``information``; ``rmse_m`` the
    point-to-plane RMS of the correspondences; ``fitness`` the share of source
    points with a correspondence; ``converged`` whether one more Gauss-Newton
    step would lower the cost by less than one unit of χ² (Newton decrement
    ``gᵀ (H + P)⁻¹ g / σ̂² < 1``, ``P`` the solve's prior); ``n_patches`` the independent patches the
    information was counted over; ``residual_mad_m`` the robust residual
    scale ``1.4826 · median |r_i|`` over all correspondences, free of the
    kernel (``residual_sigma_m`` is weighted by it, and shrinks with it).
    """

    T_target_source: FloatArray
    information: FloatArray
    eigenvalues: FloatArray
    eigenvectors: FloatArray
    rmse_m: float
    n_correspondences: int
    fitness: float
    converged: bool
    residual_sigma_m: float
    n_patches: int = 0
    residual_mad_m: float = 0.0


def _patch_scores(q: FloatArray, scores: FloatArray, patch_m: float) -> FloatArray:
    """Sum of the rows of ``scores`` (K, P) per cube of edge ``patch_m`` holding ``q`` (K, 3)."""
    keys = np.floor(q / patch_m).astype(np.int64)
    keys -= keys.min(axis=0)
    extent = keys.max(axis=0) + 1
    linear = (keys[:, 0] * extent[1] + keys[:, 1]) * extent[2] + keys[:, 2]
    _, inverse = np.unique(linear, return_inverse=True)
    inverse = inverse.ravel()
    n_patches = int(inverse.max()) + 1
    return np.stack(
        [np.bincount(inverse, scores[:, k], n_patches) for k in range(scores.shape[1])], axis=1
    )


def _cylinder_term(
    m: _Matches,
    T: FloatArray,
    J: FloatArray,
    w: FloatArray,
    surfaces: _Surfaces,
    seen: NDArray[np.bool_],
) -> FloatArray:
    """``Σ_c B_c C_c B_cᵀ``: the target cylinders' own errors in score space (P, P)."""
    out = np.zeros((J.shape[1], J.shape[1]))
    moved = transform(T, m.p)
    for c in np.flatnonzero(seen[6:]):
        on = (m.cylinder == c) & (w > 0)
        cov = surfaces.covariances[c]
        if not on.any() or not np.any(cov):
            continue
        axis_point, d = surfaces.cylinders[c, :3], surfaces.cylinders[c, 3:6]
        s = (moved[on] - axis_point) @ d
        dr = np.hstack([-m.n[on], -s[:, None] * m.n[on]])  # ∂r/∂[P₀, d]
        B = (J[on] * w[on, None]).T @ dr
        out += B @ cov[:6, :6] @ B.T
    return out


def _information(
    m: _Matches,
    T: FloatArray,
    dR: FloatArray,
    n_source: int,
    robust_kernel_m: float,
    patch_m: float,
    prior: FloatArray,
    plane_bias_rel: float,
    surfaces: _Surfaces,
    prediction_covariance: FloatArray | None = None,
) -> Registration:
    """The registration at ``T``: sandwich information of the pose, radius offsets marginalised.

    ``prediction_covariance`` (6, 6), when given, is an error of the clouds'
    frames that no residual shows (:func:`pipeslam.frontend.deskew.reference_covariance`);
    it is added to the covariance, ``Λ' = (Λ⁻¹ + Σ)⁻¹ = Λ (I + Σ Λ)⁻¹``
    (written without ``Λ⁻¹``: a pipe's ``Λ`` is near-singular).
    """
    r, w, J, H, g = _normal_equations(m, T, dR, robust_kernel_m)
    _check_weight(w, len(m.p))
    sigma2 = float(np.sum(w * r**2) / (w.sum() - 6.0))
    if sigma2 <= 0.0:
        raise EstimationError(
            "registration: residuals are exactly zero, the information is unbounded"
        )
    seen = np.concatenate([np.ones(6, bool), np.diag(H)[6:] > 0])  # cylinders met
    H, g, prior, J = H[np.ix_(seen, seen)], g[seen], prior[seen], J[:, seen]
    used = w > 0
    s_g = _patch_scores(m.q[used], J[used] * (w * r)[used, None], patch_m)
    n_patches = len(s_g)
    if n_patches <= len(H):
        raise EstimationError(
            f"registration: the correspondences fall in only {n_patches} patches of "
            f"{patch_m} m, too few to estimate their correlation"
        )
    M = (n_patches / (n_patches - 1.0)) * (s_g.T @ s_g)
    plane = used & (m.cylinder < 0)
    if plane_bias_rel > 0.0 and plane.any():  # a shared offset b of the plane residuals
        sigma_b = plane_bias_rel * 1.4826 * float(np.median(np.abs(r[plane])))
        B = (J[plane] * w[plane, None]).sum(axis=0)  # score per unit b
        M = M + sigma_b**2 * np.outer(B, B)
    M = M + _cylinder_term(m, T, J[:, : len(H)], w, surfaces, seen)
    full = H @ np.linalg.solve(M, H)
    # marginal information of the pose: Schur complement of the radius offsets
    information = full[:6, :6] - full[:6, 6:] @ np.linalg.solve(full[6:, 6:], full[6:, :6])
    information = 0.5 * (information + information.T)
    if prediction_covariance is not None:
        information = np.linalg.solve(np.eye(6) + information @ prediction_covariance, information)
        information = 0.5 * (information + information.T)
    eigenvalues, eigenvectors = np.linalg.eigh(information)
    step = np.linalg.solve(H + np.diag(prior), g)  # the step the iteration would take next
    decrement = float(g @ step) / sigma2
    return Registration(
        T_target_source=T,
        information=information,
        eigenvalues=eigenvalues,
        eigenvectors=eigenvectors,
        rmse_m=float(np.sqrt(np.mean(r**2))),
        n_correspondences=len(m.p),
        fitness=len(m.p) / n_source,
        converged=decrement < 1.0,
        residual_sigma_m=float(np.sqrt(sigma2)),
        n_patches=n_patches,
        residual_mad_m=float(1.4826 * np.median(np.abs(r))),
    )
