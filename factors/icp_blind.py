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

The factor's error ``e`` (6,) enters only through ``c = L e``.  With ``M``
(6, 4) a basis of the twists that have no blind coordinate (``L M = 0``),
``e = N c + M b`` and, in those coordinates, ``Λ_cc = NᵀΛN``,
``Λ_cb = NᵀΛM``, ``Λ_bb = MᵀΛM``; the *marginal* information about ``c`` is

    Λ_c = Λ_cc − Λ_cb Λ_bb⁺ Λ_bc        (2, 2; = (L Λ⁻¹ Lᵀ)⁻¹ for Λ > 0)

(:func:`blind_marginal_information`).  What enters the graph is only its
axial part with the roll marginalised too, ``λ_a = Λ_c[1,1] − Λ_c[0,1]²/Λ_c[0,0]``:

    Λ_kept = λ_a · L₂ᵀ L₂        (rank 1, L₂ the axial row of L),

plus ``floor_rel·λ_max·I`` so that it factorises.  Not a conditional block:
that is the information *given the ICP's own estimate* of the other
directions, and where the registration's slide is correlated with a tilt, a
lateral shift or a roll the graph takes from elsewhere (the axis fits, the
IMU), conditioning on the graph's value claims a fraction of a millimetre on a
slide the registration knows to millimetres or centimetres.  Measured: on the
demo mission a 4–6 cm slide correlated with a tilt moved the encoder scale by
0.8 %; on the sewer mission (seed 32) the first moving keyframe's slide,
correlated with its roll, held 0.09 mm given the roll against a marginal
1.9 mm and a true error of 2.8 mm, and set the encoder scale 1.6 % off for
the next 9 m.  ``Λ_kept ≤ Λ`` in the Loewner order; the registration's roll
information is dropped (roll comes from the IMU's gravity and gyro).  The
Schur complements need no inverse of ``Λ``, so a blind direction the
registration knows nothing about (a featureless pipe's slide, zero
information) keeps zero information.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from pipeslam.errors import InputError

__all__ = ["axial_information", "blind_marginal_information", "cylinder_blind_information"]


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
    """ICP marginal information (6, 6) about the slide along the axis only (module docstring).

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
    axial_row = _blind_rows(d / np.linalg.norm(d), np.asarray(point, dtype=float))[1]
    sym = np.asarray(information, dtype=float)
    lam_max = max(float(np.linalg.eigvalsh(0.5 * (sym + sym.T))[-1]), 0.0)
    return axial_information(marginal) * np.outer(axial_row, axial_row) + floor_rel * lam_max * np.eye(6)


def axial_information(blind_marginal: ArrayLike) -> float:
    """``λ_a`` (1/m²): the axial slide's information with the roll marginalised, from the (2, 2) ``Λ_c``.

    Zero when the registration holds nothing along the axis (never negative).
    """
    m = np.asarray(blind_marginal, dtype=float)
    roll = m[0, 1] ** 2 / m[0, 0] if m[0, 0] > 0.0 else 0.0
    return max(float(m[1, 1] - roll), 0.0)
