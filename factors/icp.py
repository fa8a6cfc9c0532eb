"""ICP factor: relative pose of two keyframes with the front end's 6×6 information.

``BetweenFactorPose3(X(i), X(j), T_i_j)`` with error
``Log(T_i_j⁻¹ · T_map_base_i⁻¹ · T_map_base_j)`` (6,) in tangent order
``[rx ry rz tx ty tz]`` of base j, whitened by ``noiseModel.Gaussian.Information``
so that weak directions (along a featureless pipe, roll in a round pipe) stay
weak instead of being rounded to a diagonal.

The information matrix from a front end can be numerically semi-definite
(a degenerate direction gives a zero or slightly negative eigenvalue).  It is
symmetrised; only if its Cholesky factorisation fails is ``λ·I`` added, with
the smallest ``λ`` (starting at ``max(0, −λ_min) + 1e-12·λ_max`` and growing
tenfold) that makes it factorisable, and a log line says so.  No eigenvalue is
clipped or discarded otherwise.
"""

from __future__ import annotations

import logging

import gtsam
import numpy as np
from numpy.typing import ArrayLike

from pipeslam.errors import InputError

from ._common import as_pose3

__all__ = ["make_icp_factor", "regularize_information"]

log = logging.getLogger(__name__)


def regularize_information(information: ArrayLike) -> tuple[np.ndarray, float]:
    """Symmetric, Cholesky-factorisable copy of a 6×6 information matrix.

    Returns
    -------
    information : ndarray, shape (6, 6)
        ``(Λ + Λᵀ)/2``, plus ``λ·I`` only when Cholesky fails.
    floor : float
        The ``λ`` added (0.0 when none was needed).
    """
    info = np.asarray(information, dtype=float)
    if info.shape != (6, 6) or not np.all(np.isfinite(info)):
        raise InputError(f"ICP information must be a finite 6x6 matrix, got shape {info.shape}")
    info = 0.5 * (info + info.T)
    try:
        np.linalg.cholesky(info)
        return info, 0.0
    except np.linalg.LinAlgError:
        pass
    eig = np.linalg.eigvalsh(info)
    if eig[-1] <= 0.0:
        raise InputError(f"ICP information has no positive eigenvalue (max {eig[-1]:.3g})")
    floor = max(0.0, -eig[0]) + 1e-12 * eig[-1]
    while True:
        candidate = info + floor * np.eye(6)
        try:
            np.linalg.cholesky(candidate)
            return candidate, floor
        except np.linalg.LinAlgError:
            floor *= 10.0


def make_icp_factor(
    key_i: int,
    key_j: int,
    T_i_j: gtsam.Pose3 | ArrayLike,
    information: ArrayLike,
    *,
    translation_first: bool = False,
) -> gtsam.BetweenFactorPose3:
    """Built-in relative-pose factor with a full information matrix.

    Parameters
    ----------
    key_i, key_j : int
        Keys of the two ``T_map_base`` poses.
    T_i_j : gtsam.Pose3 or array-like, shape (4, 4)
        Registered pose of base j in base i (``T_base_i_base_j``).
    information : array-like, shape (6, 6)
        Inverse covariance of the registration in the tangent of base j,
        order ``[rx ry rz tx ty tz]``; ``translation_first=True`` accepts
        ``[tx ty tz rx ry rz]`` (as many ICP libraries give it) and reorders.
    """
    info = np.asarray(information, dtype=float)
    if translation_first and info.shape == (6, 6):
        order = [3, 4, 5, 0, 1, 2]
        info = info[np.ix_(order, order)]
    info, floor = regularize_information(info)
    if floor > 0.0:
        log.info(
            "ICP information between keys %d and %d is not positive definite; added %.3g*I",
            key_i,
            key_j,
            floor,
        )
    noise = gtsam.noiseModel.Gaussian.Information(info)
    return gtsam.BetweenFactorPose3(key_i, key_j, as_pose3(T_i_j, "ICP T_i_j"), noise)
