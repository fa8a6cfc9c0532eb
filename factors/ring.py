"""Ring factor: a laser ring's triangulated wall points on the pipe cylinder.

The structured-light front end gives each triangulated point ``p_i`` (N, 3)
in the base frame with its 3×3 covariance ``Σ_i`` (base frame; range error
dominates, along the viewing ray).  Only the component along the wall normal
moves a point off the cylinder, so each point's distance sigma is

    σ_i = √(n_iᵀ Σ_i n_i),   n_i = R_base_axis · (0, q_iy, q_iz)/ρ_i,

with ``q_i`` the point in the axis frame of the guessed ``T_base_axis``
(pass the current estimate ``X(k)⁻¹·A(j)``; the default, the axis along base x
through the base origin, ``n_i = (0, p_iy, p_iz)/‖(p_iy, p_iz)‖``, is right only
for a robot centred in the pipe).  The error is then the cylinder
factor's ``e_i = √(q_iy² + q_iz²) − r`` (see :mod:`pipeslam.factors.cylinder`).
The sigmas are fixed when the factor is built; rebuild it when the estimate of
``T_base_axis`` has moved by much more than the pipe's wall slope.
"""

from __future__ import annotations

import gtsam
import numpy as np
from numpy.typing import ArrayLike

from pipeslam.errors import InputError

from ._common import Kernel
from .cylinder import make_cylinder_factor

__all__ = ["make_ring_factor", "ring_point_sigmas", "ring_point_sigmas_rank1"]


def _wall_normals(p: np.ndarray, T_base_axis: gtsam.Pose3 | None) -> np.ndarray:
    """Unit wall normals (N, 3) in the base frame of points ``p`` (N, 3) about the guessed axis."""
    if T_base_axis is None:
        R_ba, t_ba = np.eye(3), np.zeros(3)
    else:
        R_ba, t_ba = T_base_axis.rotation().matrix(), T_base_axis.translation()
    q = (p - t_ba) @ R_ba
    q[:, 0] = 0.0
    rho = np.sqrt(q[:, 1] ** 2 + q[:, 2] ** 2)
    if np.any(rho < 1e-9):
        raise InputError(
            "ring points_base has a point on the pipe axis: its wall normal is undefined"
        )
    return (q / rho[:, None]) @ R_ba.T


def ring_point_sigmas(
    points_base: ArrayLike,
    covariances_base: ArrayLike,
    T_base_axis: gtsam.Pose3 | None = None,
    *,
    min_sigma_m: float = 1e-5,
) -> np.ndarray:
    """Per-point wall-normal sigma ``√(nᵀ Σ n)`` (N,) m, at least ``min_sigma_m``.

    Parameters
    ----------
    points_base : array-like, shape (N, 3)
        Triangulated ring points in the base frame (m).
    covariances_base : array-like, shape (N, 3, 3)
        Their covariances in the base frame (m²).
    T_base_axis : gtsam.Pose3, optional
        Guessed pipe axis frame in the base frame; base x through the origin if omitted.
    """
    p = np.asarray(points_base, dtype=float)
    cov = np.asarray(covariances_base, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or cov.shape != (p.shape[0], 3, 3):
        raise InputError(
            f"ring points_base (N, 3) and covariances_base (N, 3, 3) disagree: "
            f"got {p.shape} and {cov.shape}"
        )
    n = _wall_normals(p, T_base_axis)
    var = np.einsum("ni,nij,nj->n", n, cov, n)
    return np.sqrt(np.maximum(var, min_sigma_m**2))


def ring_point_sigmas_rank1(
    points_base: ArrayLike,
    gradients_base: ArrayLike,
    sigma_rc_px: float,
    T_base_axis: gtsam.Pose3 | None = None,
    *,
    min_sigma_m: float = 1e-5,
) -> np.ndarray:
    """:func:`ring_point_sigmas` of the triangulation's rank-1 covariances ``Σᵢ = σ_rc²·gᵢgᵢᵀ``.

    Then ``nᵀΣn = σ_rc²·(n·g)²``, so ``σᵢ = max(σ_rc·|nᵢ·gᵢ|, min_sigma_m)`` (N,) m
    without forming the (N, 3, 3) covariances.

    Parameters
    ----------
    points_base : array-like, shape (N, 3)
        Triangulated ring points in the base frame (m).
    gradients_base : array-like, shape (N, 3)
        ``gᵢ = ∂Pᵢ/∂r_c`` in the base frame (m/px).
    sigma_rc_px : float
        1-σ noise of the image radius r_c (px).
    T_base_axis : gtsam.Pose3, optional
        Guessed pipe axis frame in the base frame; base x through the origin if omitted.
    """
    p = np.asarray(points_base, dtype=float)
    g = np.asarray(gradients_base, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or g.shape != p.shape:
        raise InputError(
            f"ring points_base (N, 3) and gradients_base (N, 3) disagree: got {p.shape} and {g.shape}"
        )
    n = _wall_normals(p, T_base_axis)
    return np.maximum(sigma_rc_px * np.abs((n * g).sum(axis=1)), min_sigma_m)


def make_ring_factor(
    key_x: int,
    key_a: int,
    key_r: int,
    points_base: ArrayLike,
    covariances_base: ArrayLike,
    *,
    T_base_axis: gtsam.Pose3 | None = None,
    kernel: Kernel = "none",
    kernel_width: float = 3.0,
) -> gtsam.CustomFactor:
    """Cylinder factor of one ring's points with sigmas from their 3×3 covariances.

    See :func:`ring_point_sigmas` for the sigmas and
    :func:`pipeslam.factors.cylinder.make_cylinder_factor` for the error.
    """
    sigmas = ring_point_sigmas(points_base, covariances_base, T_base_axis)
    return make_cylinder_factor(
        key_x, key_a, key_r, points_base, sigmas, kernel=kernel, kernel_width=kernel_width
    )
