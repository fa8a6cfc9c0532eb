"""Axial-shift factor: two keyframes saw the same wall feature, a known distance apart along the axis.

In a straight pipe the wall gives a pose nothing along the axis; a wall
feature (a joint gap, a junction's edge, the end of the pipe) seen by two
keyframes fixes their relative position along it.  Keyframe ``i`` measures
the axis as the unit vector ``d`` (3,) in its base frame, and the axial
profiles of the two keyframes' walls match when keyframe ``j``'s base lies
``Δ`` metres further along that axis (:mod:`pipeslam.estimation.axial_links`).
With ``X(i) = T_map_base_i = (R_i, t_i)`` and ``X(j) = (R_j, t_j)`` the
error (1,) is

    e = dᵀ w − Δ,     w = R_iᵀ (t_j − t_i)     (base j's origin in base i),

so only the component along the axis is observed: the relative position
across the axis and every rotation are left to the other factors (a
``BetweenFactorPose3`` would claim, however weakly, a relative rotation and
a lateral offset that nothing here measured).

Jacobians for right perturbations ``T·Exp([ω, v])`` (GTSAM's Pose3 tangent
order ``[rx ry rz tx ty tz]``): ``R_i → R_i Exp(ω_i)`` turns the axis,
``t_i → t_i + R_i v_i`` and ``t_j → t_j + R_j v_j`` move the origins:

    ∂e/∂[ω_i, v_i] = [(d × w)ᵀ, −dᵀ],     ∂e/∂[ω_j, v_j] = [0, dᵀ R_iᵀ R_j].
"""

from __future__ import annotations

from functools import partial

import gtsam
import numpy as np
from numpy.typing import ArrayLike

from pipeslam.errors import InputError

from ._common import Kernel, cross_rows, pose_rt, with_kernel

__all__ = ["axial_shift_error", "make_axial_shift_factor"]


def axial_shift_error(
    measurement: tuple[np.ndarray, float],
    this: gtsam.CustomFactor,
    values: gtsam.Values,
    jacobians: list[np.ndarray] | None,
) -> np.ndarray:
    """Error ``dᵀ R_iᵀ (t_j − t_i) − Δ`` (1,) of an axial shift; Jacobians (1, 6), (1, 6)."""
    d, shift_m = measurement
    key_i, key_j = this.keys()
    R_i, t_i = pose_rt(values, key_i)
    R_j, t_j = pose_rt(values, key_j)
    w = R_i.T @ (t_j - t_i)
    if jacobians is not None:
        jacobians[0] = np.concatenate([cross_rows(d, w), -d])[None, :]
        jacobians[1] = np.concatenate([np.zeros(3), (R_j.T @ R_i) @ d])[None, :]
    return np.array([float(d @ w) - shift_m])


def make_axial_shift_factor(
    key_i: int,
    key_j: int,
    direction_base_i: ArrayLike,
    shift_m: float,
    sigma_m: float,
    *,
    kernel: Kernel = "cauchy",
    kernel_width: float = 3.0,
) -> gtsam.CustomFactor:
    """Axial-shift factor between ``X(i)`` and ``X(j)`` (see the module docstring).

    Parameters
    ----------
    key_i, key_j : int
        Keys of the two ``T_map_base`` poses.
    direction_base_i : array-like, shape (3,)
        The pipe axis in base i's frame (normalised here).
    shift_m : float
        Measured position of base j's origin along that axis, relative to base i's (m).
    sigma_m : float
        Its 1σ (m).
    kernel, kernel_width
        Robust kernel and its threshold in sigmas.
    """
    d = np.asarray(direction_base_i, dtype=float)
    norm = float(np.linalg.norm(d)) if d.shape == (3,) else 0.0
    if not (norm > 0.0 and np.isfinite(norm) and np.isfinite(shift_m)):
        raise InputError(f"axial shift factor needs a finite direction (3,) and shift, got shape {d.shape}")
    if not (sigma_m > 0.0 and np.isfinite(sigma_m)):
        raise InputError(f"axial shift sigma must be positive and finite, got {sigma_m}")
    noise = with_kernel(gtsam.noiseModel.Isotropic.Sigma(1, float(sigma_m)), kernel, kernel_width)
    return gtsam.CustomFactor(noise, [key_i, key_j], partial(axial_shift_error, (d / norm, float(shift_m))))
