"""Many rings at once: the circular wall model, its Gauss–Newton fit and a RANSAC circle, batched.

The same wall model as :mod:`pipeslam.frontend.ring_wall` without ovality:
parameters p = (a_y, a_z, τ_y, τ_z, R), shape (..., 5), the axis through
A = (0, a_y, a_z) with direction d ∝ (1, tan τ_y, tan τ_z), and for ring
points Pᵢ (..., N, 3) in the ring frame (m) the residual
``eᵢ = ‖wᵢ‖ − R`` (+ outward), wᵢ = qᵢ − (qᵢ·d̂)d̂, qᵢ = Pᵢ − A.  With
nᵢ = wᵢ/‖wᵢ‖ and k = sec²τ/‖d‖ the Jacobian rows are
``[−n_y, −n_z, −(q·d̂)·n_y·k_y, −(q·d̂)·n_z·k_z, −1]``.

Every function works on a stack of F frames with N points each; a point
takes part only where its weight (or mask) is non-zero, so frames with
different valid points share one array and no loop runs over frames or
points.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["batch_circles", "fit_walls", "wall_residuals_batch"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

_S2_FLOOR = 1e-18  # (1 nm)²: a noiseless ring keeps finite normal equations


def _geometry(
    p: FloatArray, points: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """ρ, n_y, n_z, s = q·d̂ (each (..., N)) and k (..., 2) of the axes ``p`` (..., 5).

    Component arithmetic on (..., N) arrays: no (..., N, 3) temporaries.
    """
    tan_y, tan_z = p[..., 2:3], p[..., 3:4]
    norm_d = np.sqrt(1.0 + tan_y**2 + tan_z**2)
    dx, dy, dz = 1.0 / norm_d, tan_y / norm_d, tan_z / norm_d
    qx, qy, qz = points[..., 0], points[..., 1] - p[..., 0:1], points[..., 2] - p[..., 1:2]
    s = qx * dx + qy * dy + qz * dz
    wx, wy, wz = qx - s * dx, qy - s * dy, qz - s * dz
    rho = np.sqrt(wx * wx + wy * wy + wz * wz)
    inv = 1.0 / np.maximum(rho, 1e-12)
    k = np.concatenate([1.0 + tan_y**2, 1.0 + tan_z**2], axis=-1) / norm_d
    return rho, wy * inv, wz * inv, s, k


def wall_residuals_batch(p: FloatArray, points: FloatArray) -> FloatArray:
    """e (..., N) of points (..., N, 3) against circular walls ``p`` (..., 5), m, + outward."""
    rho, *_ = _geometry(p, points)
    return rho - p[..., 4:5]


def _residuals_jacobian_rows(p: FloatArray, points: FloatArray, J: FloatArray) -> FloatArray:
    """Residuals e (F, N) of ``points`` (F, N, 3) against walls ``p`` (F, 5); fills ``J`` (F, 5, N).

    ``J[:, i]`` is the i-th Jacobian column for every point (module docstring),
    laid out row-wise so that ``J·W·Jᵀ`` is one contiguous batched product.
    """
    rho, n_y, n_z, s, k = _geometry(p, points)
    np.negative(n_y, out=J[:, 0])
    np.negative(n_z, out=J[:, 1])
    np.multiply(s * n_y, -k[:, 0:1], out=J[:, 2])
    np.multiply(s * n_z, -k[:, 1:2], out=J[:, 3])
    J[:, 4] = -1.0
    return rho - p[:, 4:5]


def fit_walls(
    p0: FloatArray,
    points: FloatArray,
    weights: FloatArray,
    tilt_prior_rad: FloatArray,
    tilt_prior_sigma_rad: float,
    iterations: int,
) -> FloatArray:
    """Gauss–Newton fit of F circular walls at once; returns p (F, 5).

    Minimises, per frame, ``Σ wᵢeᵢ²/s² + ‖(τ − τ̄)/σ_τ‖²`` with
    ``s² = Σ wᵢeᵢ²/(Σ wᵢ − 5)`` from the current residuals (so the prior
    weighs against the ring's own noise, as in :func:`~pipeslam.frontend.ring_fit.fit_ring`).
    The wall is nearly linear in p near a circle's start (the prior bounds
    the weak tilt of a centred ring), so plain steps converge in a few
    iterations; no damping.  Each step solves ``(JᵀWJ/s² + Λ)δ = −(JᵀWe/s² + Λ(p − p̄))``
    with the Jacobian held as (F, 5, N) rows, so the normal equations are
    one contiguous batched matrix product.

    Parameters
    ----------
    p0 : (F, 5) start.
    points : (F, N, 3) ring points in the ring frame (m); rows with zero weight may hold anything finite.
    weights : (F, N) non-negative weights (0 drops a point).
    tilt_prior_rad : (2,) prior mean τ̄.
    tilt_prior_sigma_rad : prior 1-σ of each tilt.
    iterations : Gauss–Newton steps.
    """
    p = p0.copy()
    F, N = weights.shape
    dof = np.maximum(weights.sum(axis=1) - 5.0, 1.0)
    info = np.zeros(5)
    info[2:4] = 1.0 / tilt_prior_sigma_rad**2
    mean = np.zeros(5)
    mean[2:4] = tilt_prior_rad
    H_prior = np.diag(info) + 1e-12 * np.eye(5)
    J = np.empty((F, 5, N))
    for _ in range(iterations):
        e = _residuals_jacobian_rows(p, points, J)
        we = weights * e
        s2 = np.maximum((we * e).sum(axis=1) / dof, _S2_FLOOR)
        Jw = J * (weights / s2[:, None])[:, None, :]
        H = np.matmul(Jw, J.transpose(0, 2, 1)) + H_prior
        g = np.matmul(Jw, e[..., None])[..., 0] + info * (p - mean)
        p = p - np.linalg.solve(H, g[..., None])[..., 0]
    return p


def batch_circles(
    yz: FloatArray,
    valid: BoolArray,
    band_m: FloatArray,
    n_hypotheses: int,
    rng: np.random.Generator,
    score_stride: int = 4,
) -> tuple[FloatArray, FloatArray, BoolArray]:
    """RANSAC circles of F rings at once: centres (F, 2), radii (F,), inliers (F, N).

    Per frame, circles through ``n_hypotheses`` random triplets of its valid
    points are scored by how many of every ``score_stride``-th point lie
    within ``band_m`` (F,) of them; the best one's inliers (all points) are
    refitted algebraically (Kåsa: y² + z² = 2c_y y + 2c_z z + k, weighted
    normal equations).  A frame with fewer than 3 valid points gets no inliers.
    """
    F, N = valid.shape
    n_valid = valid.sum(axis=1)
    pick = (rng.random((F, n_hypotheses * 3)) * np.maximum(n_valid, 1)[:, None]).astype(np.intp)
    if not (valid == (np.arange(N) < n_valid[:, None])).all():  # rows not already valid-first
        pick = np.take_along_axis(np.argsort(~valid, axis=1, kind="stable"), pick, axis=1)
    rows = np.arange(F)[:, None]
    y, z = yz[..., 0], yz[..., 1]
    ty, tz = y[rows, pick].reshape(F, n_hypotheses, 3), z[rows, pick].reshape(F, n_hypotheses, 3)
    ya, yb, yc = ty[..., 0], ty[..., 1], ty[..., 2]
    za, zb, zc = tz[..., 0], tz[..., 1], tz[..., 2]
    sa, sb, sc = ya * ya + za * za, yb * yb + zb * zb, yc * yc + zc * zc
    dz_a, dz_b, dz_c = zb - zc, zc - za, za - zb
    det = 2.0 * (ya * dz_a + yb * dz_b + yc * dz_c)  # the triplet's circumcentre (F, H)
    ok = np.abs(det) > 1e-12
    det = np.where(ok, det, 1.0)
    cy = (sa * dz_a + sb * dz_b + sc * dz_c) / det
    cz = -(sa * (yb - yc) + sb * (yc - ya) + sc * (ya - yb)) / det
    r = np.hypot(ya - cy, za - cz)
    # |d − r| < band as r_lo² < d² < r_hi² (no square root per scored point)
    hi2 = (r + band_m[:, None]) ** 2
    lo = r - band_m[:, None]
    lo2 = np.where(lo > 0.0, lo * lo, -1.0)
    sy, sz, sv = y[:, ::score_stride], z[:, ::score_stride], valid[:, ::score_stride]
    d2 = (sy[:, None, :] - cy[..., None]) ** 2 + (sz[:, None, :] - cz[..., None]) ** 2
    near = (d2 < hi2[..., None]) & (d2 > lo2[..., None]) & sv[:, None, :]
    score = np.where(ok, near.sum(axis=-1), -1)
    best = np.argmax(score, axis=1)
    take = np.arange(F)
    cy_b, cz_b = cy[take, best], cz[take, best]
    d2_all = (y - cy_b[:, None]) ** 2 + (z - cz_b[:, None]) ** 2
    inliers = (d2_all < hi2[take, best][:, None]) & (d2_all > lo2[take, best][:, None])
    inliers &= valid & (n_valid >= 3)[:, None]
    # (F, 3, N) rows, so the normal equations are one contiguous batched product
    A = np.stack([2.0 * y, 2.0 * z, np.ones_like(y)], axis=1)
    Aw = A * inliers[:, None, :]
    M = np.matmul(Aw, A.transpose(0, 2, 1)) + 1e-12 * np.eye(3)
    sol = np.linalg.solve(M, np.matmul(Aw, (y * y + z * z)[..., None]))[..., 0]
    centre = sol[:, :2]
    radius = np.sqrt(np.maximum(sol[:, 2] + (centre * centre).sum(-1), 0.0))
    return centre, radius, inliers
