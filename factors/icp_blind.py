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

The factor's error ``e`` (6,) enters only through ``c = L e``, so what is kept
is the ICP's *marginal* information about ``c``.  With ``M`` (6, 4) a basis
of the twists that have no blind coordinate (``L M = 0``), ``e = N c + M b``
and, in those coordinates, ``Λ_cc = NᵀΛN``, ``Λ_cb = NᵀΛM``, ``Λ_bb = MᵀΛM``:

    Λ_kept = Lᵀ (Λ_cc − Λ_cb Λ_bb⁺ Λ_bc) L        (rank 2; = Lᵀ (L Λ⁻¹ Lᵀ)⁻¹ L for Λ > 0),

plus ``floor_rel·λ_max·I`` so that it factorises.  Not the conditional block
``Nᵀ Λ N`` (``N = [ξ_roll, ξ_axial]``): that is the information about ``c``
*given the ICP's own estimate* of the four other directions, and where the
registration's axial slide is correlated with a tilt or a lateral shift the
graph does not share, it claims millimetres on an axial step that the
registration knows to centimetres (measured on the demo mission: slides of
4–6 cm short entered as a few mm and moved the encoder scale estimate by 0.8 %).
``Λ_kept ≤ Λ`` in the Loewner order.  The Schur complement needs no inverse
of ``Λ``, so a blind direction the registration knows nothing about (a
featureless pipe's slide, zero information) keeps zero information.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from pipeslam.errors import InputError

__all__ = ["blind_marginal_information", "cylinder_blind_information"]


def blind_marginal_information(
    information: ArrayLike, direction: ArrayLike, point: ArrayLike
) -> np.ndarray:
    """Marginal information (2, 2) of the blind coordinates ``c = [roll, axial] = L e``.

    ``Λ_cc − Λ_cb Λ_bb⁺ Λ_bc`` (module docstring), symmetric; zero where the
    registration holds nothing.  Shapes as :func:`cylinder_blind_information`.
    """
    info = np.asarray(information, dtype=float)
    d = np.asarray(direction, dtype=float)
    p = np.asarray(point, dtype=float)
    if info.shape != (6, 6) or d.shape != (3,) or p.shape != (3,):
        raise InputError(
            f"cylinder_blind_information needs (6, 6), (3,), (3,); got {info.shape}, {d.shape}, {p.shape}"
        )
    L = _blind_rows(d / np.linalg.norm(d), p)
    N = np.zeros((6, 2))
    N[:3, 0], N[3:, 0] = L[0, :3], L[1, :3]
    N[3:, 1] = L[1, 3:]
    M = np.linalg.svd(L)[2][2:].T  # (6, 4): the twists with no blind coordinate (L M = 0)
    sym = 0.5 * (info + info.T)
    cc, cb, bb = N.T @ sym @ N, N.T @ sym @ M, M.T @ sym @ M
    marginal = cc - cb @ np.linalg.pinv(bb, rcond=1e-12, hermitian=True) @ cb.T
    return 0.5 * (marginal + marginal.T)


def _blind_rows(d: np.ndarray, p: np.ndarray) -> np.ndarray:
    """``L`` (2, 6) for the unit axis direction ``d`` through ``p``."""
    L = np.zeros((2, 6))
    L[0, :3] = d
    L[1, :3], L[1, 3:] = np.cross(p, d), d
    return L


def cylinder_blind_information(
    information: ArrayLike, direction: ArrayLike, point: ArrayLike, *, floor_rel: float = 1e-9
) -> np.ndarray:
    """ICP marginal information (6, 6) about the axis slide and the roll about the axis only.

    Parameters
    ----------
    information : array-like, shape (6, 6)
        Registration information in base j's tangent ``[rx ry rz tx ty tz]``.
    direction, point : array-like, shape (3,)
        The pipe axis in base j's frame: unit direction (either sign) and a point on it (m).
    floor_rel : float
        Information ``floor_rel·λ_max`` added on every direction (keeps it positive definite).
    """
    marginal = blind_marginal_information(information, direction, point)
    d = np.asarray(direction, dtype=float)
    L = _blind_rows(d / np.linalg.norm(d), np.asarray(point, dtype=float))
    sym = np.asarray(information, dtype=float)
    lam_max = max(float(np.linalg.eigvalsh(0.5 * (sym + sym.T))[-1]), 0.0)
    return L.T @ marginal @ L + floor_rel * lam_max * np.eye(6)
