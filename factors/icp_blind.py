"""The part of an ICP registration's information that a pipe's cylinder cannot give.

In a pipe the same wall points feed two kinds of factor: each keyframe's
local axis fit (:mod:`pipeslam.factors.axis_line`: the pose across the axis
and its tilt to it) and the ICP between keyframes.  Adding the ICP's full
information counts the wall twice in those four directions.  What the
cylinder never sees are the two twists that leave it invariant: sliding
along its axis and rolling about it.  In the tangent of base j (order
``[rx ry rz tx ty tz]``, right perturbation ``T·Exp([ω, v])``), with the axis
through ``p`` (3,) along unit ``d`` (3,) in base j's frame, they are

    ξ_roll = [d, p × d],   ξ_axial = [0, d],

and their coordinates of a twist ``[ω, v]`` are ``roll = d·ω`` and
``axial = d·(v + ω × p) = (p × d)·ω + d·v`` (the axial velocity of the axis
point), i.e. rows ``L = [[dᵀ, 0], [(p×d)ᵀ, dᵀ]]`` with ``L [ξ_roll, ξ_axial] = I``.
The ICP's information about them with the other four directions known
(the axis factors fix those) is the block ``Λ_NN = Nᵀ Λ N``, ``N = [ξ_roll,
ξ_axial]``; as a 6×6 information it is ``Lᵀ Λ_NN L`` (rank 2), plus
``floor_rel·λ_max·I`` so that it factorises.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from pipeslam.errors import InputError

__all__ = ["cylinder_blind_information"]


def cylinder_blind_information(
    information: ArrayLike, direction: ArrayLike, point: ArrayLike, *, floor_rel: float = 1e-9
) -> np.ndarray:
    """ICP information (6, 6) kept only along the axis slide and the roll about the axis.

    Parameters
    ----------
    information : array-like, shape (6, 6)
        Registration information in base j's tangent ``[rx ry rz tx ty tz]``.
    direction, point : array-like, shape (3,)
        The pipe axis in base j's frame: unit direction (either sign) and a point on it (m).
    floor_rel : float
        Information ``floor_rel·λ_max`` added on every direction (keeps it positive definite).
    """
    info = np.asarray(information, dtype=float)
    d = np.asarray(direction, dtype=float)
    p = np.asarray(point, dtype=float)
    if info.shape != (6, 6) or d.shape != (3,) or p.shape != (3,):
        raise InputError(
            f"cylinder_blind_information needs (6, 6), (3,), (3,); got {info.shape}, {d.shape}, {p.shape}"
        )
    d = d / np.linalg.norm(d)
    pxd = np.cross(p, d)
    N = np.zeros((6, 2))
    N[:3, 0], N[3:, 0] = d, pxd
    N[3:, 1] = d
    L = np.zeros((2, 6))
    L[0, :3] = d
    L[1, :3], L[1, 3:] = pxd, d
    sym = 0.5 * (info + info.T)
    kept = L.T @ (N.T @ sym @ N) @ L
    lam_max = float(np.linalg.eigvalsh(sym)[-1])
    return kept + floor_rel * max(lam_max, 0.0) * np.eye(6)
