"""A structured-light laser-ring rig, modelled physically (independently of pipeslam's triangulation).

Ring-sensor frame: x along the rig's axis.  The laser cone's apex is at
``(−t_z, 0, 0)``; its ray at azimuth θ has direction ``(cos α, sin α cos θ, sin α sin θ)``
and hits the wall at P.  The pinhole camera at the origin (focal f_c px,
looking along x) sees P at image radius ``r_c = f_c·√(P_y² + P_z²)/P_x`` and image
angle θ (the apex is on the optical axis).  The recorded image has its origin
offset: image coordinates are ``r_c(cos θ, sin θ) + center_px``.  Each frame
reports the radius of that curve at N equally spaced image angles γ_i about the
recorded origin: θ is solved per γ_i by the fixed point
``θ ← θ + γ_i − γ(θ)``, one cast per round.

Imperfections: sub-pixel noise on the radii; cable shadows (fixed sectors →
no laser); whole frames without laser; reflections — a stretch of the ring
seen k times farther than the wall, ``r_c' = r_p + (r_c − r_p)/k`` with
``r_p = f_c·tan α`` (more likely with an obstacle just ahead); rays that
leave the pipe (open end, branch) show no laser.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from pipeslam.sim.pipe import Pipe
from pipeslam.sim.raycast import cast_rays
from pipeslam.sim.scenario import RingSim
from pipeslam.types import RingFrame

__all__ = ["image_angles", "simulate_rings"]

FloatArray = NDArray[np.float64]


def image_angles(n: int) -> FloatArray:
    """The N recorded image angles γ_i = 2πi/N (rad)."""
    return 2 * np.pi * np.arange(n) / n


def _radii(spec: RingSim, pipe: Pipe, T_W_ring: FloatArray, theta: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Image coordinates (F, N, 2) incl. the centre offset, for cone azimuths ``theta`` (F, N)."""
    alpha = np.radians(spec.cone_half_angle_deg)
    f, n = theta.shape
    d_ring = np.stack([np.full_like(theta, np.cos(alpha)), np.sin(alpha) * np.cos(theta),
                       np.sin(alpha) * np.sin(theta)], axis=-1)
    R = T_W_ring[:, None, :3, :3]
    apex_W = T_W_ring[:, :3, 3] - spec.baseline_m * T_W_ring[:, :3, 0]
    d_W = np.einsum("fnij,fnj->fni", np.broadcast_to(R, (f, n, 3, 3)), d_ring).reshape(-1, 3)
    o_W = np.repeat(apex_W, n, axis=0)
    hits = cast_rays(pipe, o_W, d_W, 50.0)
    P_W = hits.points.reshape(f, n, 3)
    P_ring = np.einsum("fji,fnj->fni", T_W_ring[:, :3, :3], P_W - T_W_ring[:, None, :3, 3])
    r_c = spec.focal_px * np.hypot(P_ring[..., 1], P_ring[..., 2]) / P_ring[..., 0]
    gamma = np.arctan2(P_ring[..., 2], P_ring[..., 1])
    uv = r_c[..., None] * np.stack([np.cos(gamma), np.sin(gamma)], axis=-1) + np.asarray(spec.center_px)
    return uv, P_ring


def simulate_rings(
    spec: RingSim,
    pipe: Pipe,
    pose_W_ring: Callable[[FloatArray], FloatArray],
    times_s: FloatArray,
    stamps_ns: NDArray[np.int64],
    rng: np.random.Generator,
    obstacle_ahead: NDArray[np.bool_],
) -> list[RingFrame]:
    """Ring frames captured at mission times ``times_s`` (F,), stamped ``stamps_ns``.

    ``obstacle_ahead`` (F,) raises the reflection probability of those frames.  The rig is
    simulated with its true calibration (nominal + the ``*_error`` fields).
    """
    f = len(times_s)
    spec = spec.model_copy(update={  # the true rig
        "focal_px": spec.focal_px + spec.focal_error_px,
        "cone_half_angle_deg": spec.cone_half_angle_deg + spec.cone_half_angle_error_deg,
        "baseline_m": spec.baseline_m + spec.baseline_error_m,
    })
    gam = image_angles(spec.n_angles)
    T = pose_W_ring(np.asarray(times_s, dtype=float))
    theta = np.broadcast_to(gam, (f, spec.n_angles)).copy()
    for _ in range(8):
        uv, _ = _radii(spec, pipe, T, theta)
        err = np.nan_to_num(np.angle(np.exp(1j * (gam - np.arctan2(uv[..., 1], uv[..., 0])))))
        if np.abs(err).max() < 1e-9:
            break
        theta = theta + err
    radius = np.hypot(uv[..., 0], uv[..., 1])
    radius = radius + spec.noise_px * rng.standard_normal(radius.shape)
    gam_deg = np.degrees(gam)
    for lo, hi in spec.shadow_sectors_deg:
        shadow = ((gam_deg - lo) % 360.0) <= ((hi - lo) % 360.0)
        radius[:, shadow] = np.nan
    r_p = spec.focal_px * np.tan(np.radians(spec.cone_half_angle_deg))
    p_ref = np.where(obstacle_ahead, spec.reflection_prob * spec.reflection_obstacle_gain, spec.reflection_prob)
    reflect = rng.random(f) < np.minimum(p_ref, 1.0)
    width = rng.uniform(*spec.reflection_width_deg, f)
    start = rng.uniform(0.0, 360.0, f)
    k = rng.uniform(*spec.reflection_scale, f)
    in_stretch = ((gam_deg[None, :] - start[:, None]) % 360.0) < width[:, None]
    stretch = reflect[:, None] & in_stretch
    radius = np.where(stretch, r_p + (radius - r_p) / k[:, None], radius)
    radius[rng.random(f) < spec.no_laser_prob] = np.nan
    return [RingFrame(t_ns=int(stamps_ns[i]), radii_px=radius[i], angles_rad=gam.copy()) for i in range(f)]
