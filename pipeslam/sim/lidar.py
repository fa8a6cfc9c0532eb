"""A forward LiDAR modelled on the Livox MID-70, with its known imperfections.

Scan pattern: two counter-rotating Risley prisms deflect the beam by
``u(t) = A·(e^{i 2π f1 t} + e^{i 2π f2 t})`` (complex angle, A = FoV/4), so the
angle from the boresight is |u| ∈ [0, FoV/2] and the azimuth arg u; with
incommensurate f1, f2 the rosette never repeats and fills the circular field
of view as it integrates.  Each point is measured at its own time, from the
sensor pose at that time (motion distortion is real); it is returned in the
LiDAR frame of that instant, stamped with its offset from the frame start.

Imperfections: blind zone; range noise σ(r) = (σ_far + σ_short·e^{−r/r_s})·k_surface;
drop-outs growing with incidence on specular surfaces; mixed-pixel returns at
range jumps between consecutive points (range between the two, tag 2);
multipath/dust outliers (tag 1..3, a few left at tag 0); good points wrongly
tagged; reflectivity 150·ρ·cos(incidence) + noise (uint8).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from pipeslam.sim.pipe import Pipe
from pipeslam.sim.raycast import cast_rays
from pipeslam.sim.scenario import LidarSim
from pipeslam.types import LidarScan

__all__ = ["rosette_directions", "simulate_scan"]

FloatArray = NDArray[np.float64]


def rosette_directions(t_s: FloatArray, fov_deg: float, prism_hz: tuple[float, float]) -> FloatArray:
    """Unit beam directions (N, 3) in the LiDAR frame (x boresight) at times ``t_s`` (N,) s."""
    a = np.radians(fov_deg) / 4.0
    u = a * (np.exp(2j * np.pi * prism_hz[0] * t_s) + np.exp(2j * np.pi * prism_hz[1] * t_s + 0.5j))
    theta, az = np.abs(u), np.angle(u)
    return np.stack([np.cos(theta), np.sin(theta) * np.cos(az), np.sin(theta) * np.sin(az)], axis=1)


def simulate_scan(
    spec: LidarSim,
    pipe: Pipe,
    pose_W_lidar: Callable[[FloatArray], FloatArray],
    frame_start_s: float,
    t_ns: int,
    rng: np.random.Generator,
) -> LidarScan:
    """One LiDAR frame starting at ``frame_start_s`` (mission seconds), stamped ``t_ns``.

    ``pose_W_lidar(t)`` gives ``T_W_lidar`` (N, 4, 4) at mission times t (N,).
    """
    n = round(spec.points_per_second / spec.frame_rate_hz)
    offset_s = np.arange(n) / spec.points_per_second
    t = frame_start_s + offset_s
    d_lidar = rosette_directions(t, spec.fov_deg, spec.prism_hz)
    T = pose_W_lidar(t)
    origins = T[:, :3, 3]
    d_world = np.einsum("nij,nj->ni", T[:, :3, :3], d_lidar)
    hits = cast_rays(pipe, origins, d_world, spec.max_range_m)
    r_true = hits.range_m
    keep = np.isfinite(r_true) & (r_true >= spec.blind_m)
    surf_idx = np.clip(hits.surface, 0, None)
    cos_inc = np.nan_to_num(hits.cos_incidence, nan=1.0)
    specular = np.array([s.specular for s in pipe.surfaces])[surf_idx]
    dropout = np.array([s.dropout for s in pipe.surfaces])[surf_idx]
    keep &= rng.random(n) >= dropout + specular * (1.0 - cos_inc**2)
    noise_k = np.array([s.noise_scale for s in pipe.surfaces])[surf_idx]
    r_safe = np.nan_to_num(r_true, nan=1.0)
    sigma = (spec.range_noise_m + spec.short_noise_m * np.exp(-r_safe / spec.short_scale_m)) * noise_k
    r = r_safe + sigma * rng.standard_normal(n)
    tag = np.zeros(n, dtype=np.uint8)
    # mixed pixels: a range jump between consecutive returns blends the two
    prev = np.roll(r_safe, 1)
    jump = keep & np.roll(keep, 1) & (np.abs(r_safe - prev) > spec.mixed_pixel_jump * np.minimum(r_safe, prev))
    jump[0] = False
    w = rng.uniform(0.2, 0.8, n)
    r = np.where(jump, w * r + (1 - w) * prev, r)
    tag[jump] = 2
    # multipath / dust: tagged outliers and a few untagged ones
    u = rng.random(n)
    outlier = keep & (u < spec.outlier_tagged + spec.outlier_untagged)
    factor = np.where(rng.random(n) < 0.7, rng.uniform(0.2, 0.95, n), rng.uniform(1.05, 1.6, n))
    r = np.where(outlier, r_safe * factor, r)
    tagged = outlier & (u < spec.outlier_tagged)
    tag[tagged] = rng.choice(np.array([1, 2, 3], dtype=np.uint8), size=int(tagged.sum()), p=[0.3, 0.4, 0.3])
    tag[outlier & ~tagged] = 0
    false = keep & ~outlier & ~jump & (rng.random(n) < spec.false_tag)
    tag[false] = 1
    rho = np.array([s.reflectivity for s in pipe.surfaces])[surf_idx]
    refl = 150.0 * rho * cos_inc + rng.normal(0.0, 3.0, n)
    refl = np.where(outlier, rng.uniform(0, 30, n), refl)
    keep &= r > spec.blind_m
    points = d_lidar[keep] * r[keep, None]
    return LidarScan(
        t_ns=t_ns,
        points=points,
        point_offset_ns=np.round(offset_s[keep] * 1e9).astype(np.int64),
        reflectivity=np.clip(np.round(refl[keep]), 0, 255).astype(np.float32),
        tag=tag[keep],
        line=np.zeros(int(keep.sum()), dtype=np.uint8),
    )
