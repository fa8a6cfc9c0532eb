"""A ring keyframe's radius with each frame's centre free: immune to the frames' sideways misplacement.

A ring keyframe stacks the rings of ~10 frames through the dead reckoning,
which cannot see the robot's sideways vibration (a few tenths of a mm on a
pipe crawler).  Each ring is a true section of the wall in its own frame,
but in the stack their centres wander sideways along the axis.  One cylinder
fitted to the stack follows the wandering with its axis: tilted by ``β``
against the rings, each ring is cut obliquely and reads ``R(1 − β²/4)`` on
average, so the radius reads short, always (simulated pirate, 0.3 mm
vibration at 2 Hz: −6.9 µm per keyframe against −0.8 µm with the true
poses; no vibration: −1.1 µm).

Here the keyframe's cylinder (its direction, tilt ``(φ, θ)`` shared) is
refitted with a sideways offset ``(o_y,f, o_z,f)`` per frame: in the axis
frame ``T`` of the stacked fit, with ``v = T⁻¹ pᵢ`` for point ``i`` of frame
``f``,

    eᵢ = ‖wᵢ‖ − R,  wᵢ = qᵢ − (qᵢ·d̂)d̂,  qᵢ = v − (0, o_y,f, o_z,f),  d ∝ (1, φ, θ)
    (the exact distance: a shear approximation ``v_y − φ v_x`` would itself be
    off by ``O(Rφ²)``, the size of the effect), Jacobian in :func:`_residuals_jacobian`,

weights ``wᵢ ∝ 1/σᵢ²`` (mean 1), Gauss–Newton to convergence.  The offsets
absorb the wandering, so the tilt comes from the rings' own shapes: weakly,
and not at all at first order for a planar ring (a rig aligned with the
pipe), so a prior of ``tilt_sigma_rad`` ties ``(φ, θ)`` to the rig's optical
axis (the rings' normal; the dead reckoning's rotations within a keyframe
are good to a few hundredths of a degree).  A tilt error ``(β_y, β_z)`` makes a ring read ``R(1 − (β_y² + β_z²)/4)``
(the distance of ``R(cos ψ, sin ψ)`` from an axis tilted by ``β`` is
``R√(1 − cos²ψ sin²β)``), so the fitted radius is returned as
``R̂(1 + (σ_φ² + σ_θ²)/4)`` with the fit's own tilt variances (one-frame wall
fits on pirate: tilt σ 0.53° / 0.63°, radius −2.8 µm, against 3.0 µm from
this formula).  The radius σ is ``σ0² (JᵀWJ)⁻¹`` at ``R``, with
``σ0² = Σ wᵢeᵢ²/(n − 3 − 2F)``.
"""

from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from pipeslam.cylinder import CylinderFit, axis_frame
from pipeslam.errors import EstimationError, InputError

__all__ = ["radius_with_frame_offsets", "refit_radius_per_frame"]

log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]

_MAX_ITERATIONS = 10
_STEP_TOL_M = 1e-9
_MAX_CHANGE_REL = 0.01


def radius_with_frame_offsets(
    points: FloatArray,
    sigma_m: FloatArray,
    frame: NDArray[np.int64],
    axis_point: FloatArray,
    axis_direction: FloatArray,
    radius_m: float,
    rig_axis: FloatArray | None = None,
    tilt_sigma_rad: float = np.radians(2.0),
) -> tuple[float, float]:
    """Radius (m) and its 1σ (m) of a ring keyframe's wall, each frame's centre free.

    Parameters
    ----------
    points : (N, 3) wall points in the keyframe's base frame, m.
    sigma_m : (N,) their wall-normal 1σ, m (> 0).
    frame : (N,) the frame each point came from (any integer labels).
    axis_point, axis_direction : (3,) the stacked fit's axis (the start and
        the frame of the tilt), base frame.
    radius_m : the stacked fit's radius (the start).
    rig_axis : (3,) the ring rig's optical axis in the base frame (the rings' normal
        when the rig is aligned with the pipe), the start and prior of the tilt;
        None: ``axis_direction``.
    tilt_sigma_rad : 1σ of that prior.

    Raises :class:`InputError` on mismatched shapes and
    :class:`EstimationError` when fewer than ``3 + 2F + 1`` points remain.
    """
    p = np.asarray(points, dtype=float)
    s = np.asarray(sigma_m, dtype=float)
    labels = np.asarray(frame)
    if p.ndim != 2 or p.shape[1] != 3 or s.shape != (len(p),) or labels.shape != (len(p),):
        raise InputError(
            f"radius_with_frame_offsets: expected (N, 3) points, (N,) sigma_m and (N,) frame, "
            f"got {p.shape}, {s.shape}, {labels.shape}"
        )
    _, f_idx = np.unique(labels, return_inverse=True)
    n_frames = int(f_idx.max()) + 1 if len(p) else 0
    n_par = 3 + 2 * n_frames
    if len(p) <= n_par:
        raise EstimationError(f"radius_with_frame_offsets: {len(p)} points for {n_par} parameters")
    T = axis_frame(axis_point, axis_direction)
    v = (p - T[:3, 3]) @ T[:3, :3]
    w = 1.0 / s**2
    w = w / w.mean()
    x0 = np.zeros(n_par)  # [o_y,0..F-1, o_z,0..F-1, φ, θ, R]
    if rig_axis is not None:
        a = T[:3, :3].T @ np.asarray(rig_axis, dtype=float)
        x0[-3:-1] = a[1:] / a[0]
    x0[-1] = radius_m
    x = x0.copy()
    prior = np.zeros(n_par)
    prior[2 * n_frames : 2 * n_frames + 2] = 1.0 / tilt_sigma_rad**2
    for _ in range(_MAX_ITERATIONS):
        e, J = _residuals_jacobian(x, v, f_idx, n_frames)
        JtWJ, JtWe = _normal_equations(J, e, w, f_idx, n_frames)
        A = JtWJ + np.diag(prior)
        g = JtWe + prior * (x - x0)
        delta = np.linalg.solve(A, -g)
        x = x + delta
        if np.max(np.abs(delta)) < _STEP_TOL_M:
            break
    e, J = _residuals_jacobian(x, v, f_idx, n_frames)
    A = _normal_equations(J, e, w, f_idx, n_frames)[0] + np.diag(prior)
    sigma0_sq = float(np.sum(w * e**2) / (len(p) - n_par))
    cov = sigma0_sq * np.linalg.inv(A)
    tilt_var = float(cov[-3, -3] + cov[-2, -2])
    return float(x[-1] * (1.0 + 0.25 * tilt_var)), float(np.sqrt(cov[-1, -1]))


def _residuals_jacobian(
    x: FloatArray, v: FloatArray, f_idx: NDArray[np.int64], n_frames: int
) -> tuple[FloatArray, FloatArray]:
    """Residuals (N,) and the Jacobian's non-zero entries (N, 5) of the module's model at ``x``, points ``v`` (N, 3).

    The axis of frame f passes through ``(0, o_y,f, o_z,f)`` along ``d ∝ (1, φ, θ)``;
    ``eᵢ = ‖wᵢ‖ − R`` with ``wᵢ = qᵢ − (qᵢ·d̂)d̂`` exactly, ``n = w/‖w‖``, so
    ``∂e/∂o = −(n_y, n_z)`` and ``∂e/∂(φ, θ) = −(q·d̂)(n_y, n_z)/‖(1, φ, θ)‖``.
    Row i of the returned array is ``[∂e/∂o_y,f, ∂e/∂o_z,f, ∂e/∂φ, ∂e/∂θ, ∂e/∂R]`` with
    ``f`` = ``f_idx[i]``: the full (N, 3 + 2F) Jacobian holds the first two in columns
    ``f`` and ``F + f`` and zeros in the other frames' columns.
    """
    norm_d = np.sqrt(1.0 + x[-3] ** 2 + x[-2] ** 2)
    d = np.array([1.0, x[-3], x[-2]]) / norm_d
    q = v - np.column_stack([np.zeros(len(v)), x[f_idx], x[n_frames + f_idx]])
    s = q @ d
    wv = q - np.outer(s, d)
    rho = np.maximum(np.linalg.norm(wv, axis=1), 1e-12)
    ny, nz = wv[:, 1] / rho, wv[:, 2] / rho
    J = np.column_stack([-ny, -nz, -s * ny / norm_d, -s * nz / norm_d, np.full(len(v), -1.0)])
    return rho - x[-1], J


def _normal_equations(
    J: FloatArray, e: FloatArray, w: FloatArray, f_idx: NDArray[np.int64], n_frames: int
) -> tuple[FloatArray, FloatArray]:
    """``JᵀWJ`` (P, P) and ``JᵀWe`` (P,), P = 3 + 2F, from the compact Jacobian (N, 5) of
    :func:`_residuals_jacobian`, residuals ``e`` (N,) and weights ``w`` (N,).

    A point touches only its own frame's two offsets, so the offsets' blocks
    are sums per frame (``np.bincount``): O(N) work instead of the dense
    product's O(N P²).
    """
    F = n_frames
    frames = np.arange(F)
    cols = (frames, F + frames)  # the columns of o_y,f and o_z,f
    wJ = w[:, None] * J
    A = np.zeros((3 + 2 * F, 3 + 2 * F))
    g = np.zeros(3 + 2 * F)

    def per_frame(values: FloatArray) -> FloatArray:
        return np.asarray(np.bincount(f_idx, weights=values, minlength=F), dtype=np.float64)

    for a in range(2):
        for b in range(a, 2):
            A[cols[a], cols[b]] = A[cols[b], cols[a]] = per_frame(wJ[:, a] * J[:, b])
        for k in range(3):
            A[cols[a], 2 * F + k] = A[2 * F + k, cols[a]] = per_frame(wJ[:, a] * J[:, 2 + k])
        g[cols[a]] = per_frame(wJ[:, a] * e)
    A[2 * F :, 2 * F :] = wJ[:, 2:].T @ J[:, 2:]
    g[2 * F :] = wJ[:, 2:].T @ e
    return A, g


def refit_radius_per_frame(
    fit: CylinderFit,
    points: FloatArray,
    sigma_m: FloatArray,
    frame: NDArray[np.int64],
    rig_axis: FloatArray | None = None,
) -> CylinderFit:
    """``fit`` (a stacked fit of ``points`` (N, 3), ``sigma_m`` (N,), ``frame`` (N,)) with the radius
    and its σ of :func:`radius_with_frame_offsets` (``rig_axis`` (3,) as there) over its
    inliers; the axis is kept.

    Returns ``fit`` unchanged (logged) when the refit has too few points or does not
    settle within ``_MAX_CHANGE_REL`` of the stacked radius (the misplacement it removes
    is worth micrometres, not a per cent).
    """
    keep = fit.inliers
    try:
        radius, sigma = radius_with_frame_offsets(
            points[keep], sigma_m[keep], frame[keep], fit.point, fit.direction, fit.radius_m, rig_axis
        )
    except (EstimationError, np.linalg.LinAlgError) as err:
        log.debug("ring keyframe radius kept from the stacked fit (%s)", err)
        return fit
    if not (np.isfinite(radius) and np.isfinite(sigma)) or abs(radius - fit.radius_m) > _MAX_CHANGE_REL * fit.radius_m:
        log.debug("ring keyframe radius kept from the stacked fit (per-frame refit %.6g m)", radius)
        return fit
    return replace(fit, radius_m=radius, radius_sigma_m=sigma)
