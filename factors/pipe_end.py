"""Pipe-end factor: a keyframe sees where the pipe's wall ends (the rim of an open end).

A pipe's wall gives a pose nothing along its axis; where the wall stops (an
open end, the rim of a cut pipe) the stop is a landmark along the axis.  The
landmark is the point ``E`` (3,) on the axis at the rim, a vector value in the
map frame (:func:`pipeslam.factors.keys.E`).  Keyframe ``k`` with
``X(k) = T_map_base = (R, t)`` measures it in its base frame as ``q`` (3,),
the fitted axis point at the rim's axial position.  The error (3,) is

    e = u − q,     u = Rᵀ (E − t),

with the Gaussian noise ``Σ = σ_a² d dᵀ + σ_c² (I − d dᵀ)`` (``d`` the fitted
axis in base k): the rim holds the axial coordinate to ``σ_a``; across the
axis ``σ_c`` is loose (the axis factors already hold that, from the same
wall) and only keeps ``E`` determined.

Jacobians for the right perturbation ``T·Exp([ω, v])`` of ``X(k)`` and an
additive one of ``E``:

    ∂e/∂[ω, v] = [[u]×, −I],     ∂e/∂E = Rᵀ.
"""

from __future__ import annotations

from functools import partial

import gtsam
import numpy as np
from numpy.typing import ArrayLike

from pipeslam.errors import InputError
from pipeslam.geometry import skew

from ._common import pose_rt

__all__ = ["make_pipe_end_factor", "pipe_end_error"]


def pipe_end_error(
    q: np.ndarray,
    this: gtsam.CustomFactor,
    values: gtsam.Values,
    jacobians: list[np.ndarray] | None,
) -> np.ndarray:
    """Error ``Rᵀ (E − t) − q`` (3,) of the end landmark seen from X(k); Jacobians (3, 6), (3, 3)."""
    key_x, key_e = this.keys()
    R, t = pose_rt(values, key_x)
    u = R.T @ (np.asarray(values.atVector(key_e), dtype=float) - t)
    if jacobians is not None:
        jacobians[0] = np.hstack([skew(u), -np.eye(3)])
        jacobians[1] = R.T
    return u - q


def make_pipe_end_factor(
    key_pose: int,
    key_end: int,
    q_base: ArrayLike,
    direction_base: ArrayLike,
    sigma_axial_m: float,
    sigma_cross_m: float,
) -> gtsam.CustomFactor:
    """The end landmark ``key_end`` seen at ``q_base`` (3,) from ``key_pose``.

    Parameters
    ----------
    key_pose, key_end : int
        Keys of ``T_map_base`` (Pose3) and of the end point ``E`` in the map (3-vector, m).
    q_base : array-like, shape (3,)
        The rim's point on the fitted axis, in the base frame (m).
    direction_base : array-like, shape (3,)
        The fitted axis direction in the base frame (either sign).
    sigma_axial_m, sigma_cross_m : float
        1σ of the rim's position along the axis and across it (m).
    """
    q = np.asarray(q_base, dtype=float)
    d = np.asarray(direction_base, dtype=float)
    if (
        q.shape != (3,)
        or d.shape != (3,)
        or not np.all(np.isfinite(q))
        or not np.linalg.norm(d) > 0
    ):
        raise InputError(
            f"pipe end factor needs a finite point (3,) and a direction (3,), got {q.shape}, {d.shape}"
        )
    if not (sigma_axial_m > 0.0 and sigma_cross_m > 0.0):
        raise InputError(
            f"pipe end sigmas must be positive, got {sigma_axial_m}, {sigma_cross_m} m"
        )
    d = d / np.linalg.norm(d)
    cov = sigma_axial_m**2 * np.outer(d, d) + sigma_cross_m**2 * (np.eye(3) - np.outer(d, d))
    noise = gtsam.noiseModel.Gaussian.Covariance(cov)
    return gtsam.CustomFactor(noise, [key_pose, key_end], partial(pipe_end_error, q))
