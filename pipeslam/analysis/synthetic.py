"""Synthetic pipe-wall clouds with known defects, for tests, notebooks and demos.

A cloud is made in pipe coordinates (chainage ``s``, clock ``θ``, radius ρ)
and mapped to the map frame along a centreline made of a straight run, an
optional horizontal circular bend and another straight run.  Defects:

- ``dent``: ρ −= depth · g(s) g(θ), raised-cosine bumps of the given length and width;
- ``obstacle``: a box top, ρ −= depth inside length × width;
- ``deposit``: a flat bed of height ``depth`` above the invert over ``length``
  (ρ = (R − depth) / cos(θ − 180°) where the bed is above the wall);
- ``joint_gap``: a circumferential band of ``length``, ρ += depth (outward);
- ``junction``: a branch pipe of radius ``width`` (m) leaving at ``clock``;
  wall points in its opening are replaced by points on the branch wall.

Noise is Gaussian along the radius (``noise_m``) plus a fraction of outliers,
roughly what a Livox MID-70 map of a pipe shows after fusion.  The base
positions run along the axis, 0.6 R below it, from chainage 0 for
``travel_m`` (default: to 1 m before the end); with ``reach_m`` every point
gets the index of a pose 0.3 m … ``reach_m`` behind it that "saw" it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from pipeslam.geometry import make_transform
from pipeslam.products import RunProducts
from pipeslam.types import Trajectory

__all__ = ["SyntheticDefect", "SyntheticPipe", "make_pipe_cloud"]

FloatArray = NDArray[np.floating[Any]]


@dataclass(frozen=True, slots=True)
class SyntheticDefect:
    """One defect: chainage of its middle (m), clock (deg), depth (m, + inward), length (m), width (deg; m for a junction's branch radius)."""

    kind: Literal["dent", "obstacle", "deposit", "joint_gap", "junction"]
    chainage_m: float
    clock_deg: float
    depth_m: float
    length_m: float
    width: float


@dataclass(slots=True)
class SyntheticPipe:
    """A generated cloud with its truth: points (N, 3) map frame, base positions (K, 3), centreline function."""

    points_map: FloatArray
    positions_map: FloatArray
    radius_m: float
    ovality: float
    length_m: float
    defects: list[SyntheticDefect] = field(default_factory=list)
    bend_start_m: float | None = None
    bend_angle_deg: float = 0.0
    bend_radius_m: float = 0.0
    point_pose_index: NDArray[np.int64] | None = None

    def to_products(self, *, sigma_per_m: float = 0.002, rate_hz: float = 10.0) -> RunProducts:
        """The cloud as an estimator's output: level poses at the positions, 0.1 s apart, with a
        covariance growing with distance (position 1σ = ``sigma_per_m`` · (1 + d) along x,
        a fifth of it across; attitude 1σ = ``sigma_per_m`` rad · (1 + d))."""
        n = len(self.positions_map)
        T = make_transform(np.tile(np.eye(3), (n, 1, 1)), self.positions_map)
        d = np.concatenate(
            [[0.0], np.cumsum(np.linalg.norm(np.diff(self.positions_map, axis=0), axis=1))]
        )
        sig = sigma_per_m * (1.0 + d)
        cov = np.zeros((n, 6, 6))
        for i, scale in enumerate((1.0, 1.0, 1.0, 1.0, 0.2, 0.2)):
            cov[:, i, i] = (scale * sig) ** 2
        t_ns = (np.arange(n) * 1e9 / rate_hz).astype(np.int64)
        return RunProducts(
            method="synthetic",
            mode="batch",
            sensor="lidar",
            trajectory=Trajectory(t_ns=t_ns, T_map_base=T, covariance=cov),
            points_map=np.asarray(self.points_map, dtype=np.float64),
            point_pose_index=self.point_pose_index,
        )


def _axis(
    s: FloatArray, bend_start: float | None, angle: float, radius: float
) -> tuple[FloatArray, FloatArray]:
    """Axis points and tangents at chainages ``s``: +x, then a left turn of ``angle`` rad (radius m), then straight."""
    s = np.asarray(s, dtype=float)
    if bend_start is None or angle == 0.0:
        p = np.stack([s, np.zeros_like(s), np.zeros_like(s)], axis=1)
        return p, np.tile([1.0, 0.0, 0.0], (len(s), 1))
    arc = radius * angle
    u = np.clip(s - bend_start, 0.0, arc) / radius
    after = np.maximum(s - bend_start - arc, 0.0)
    before = np.minimum(s - bend_start, 0.0)
    x = bend_start + before + radius * np.sin(u) + after * np.cos(angle)
    y = radius * (1.0 - np.cos(u)) + after * np.sin(angle)
    heading = u
    t = np.stack([np.cos(heading), np.sin(heading), np.zeros_like(s)], axis=1)
    return np.stack([x, y, np.zeros_like(s)], axis=1), t


def _bump(x: FloatArray, half: float) -> FloatArray:
    return np.where(np.abs(x) < half, 0.5 * (1.0 + np.cos(np.pi * x / half)), 0.0)


def _wrap_deg(a: FloatArray) -> FloatArray:
    return (a + 180.0) % 360.0 - 180.0


def make_pipe_cloud(
    *,
    length_m: float = 6.0,
    radius_m: float = 0.15,
    ovality: float = 0.0,
    ovality_axis_deg: float = 0.0,
    defects: list[SyntheticDefect] | None = None,
    bend_start_m: float | None = None,
    bend_angle_deg: float = 0.0,
    bend_radius_m: float = 1.0,
    density_per_cm2: float = 2.0,
    noise_m: float = 0.003,
    outlier_fraction: float = 0.002,
    travel_m: float | None = None,
    reach_m: float | None = None,
    seed: int = 0,
) -> SyntheticPipe:
    """A pipe wall cloud from chainage 0 to ``length_m`` with the given defects (see module docstring)."""
    rng = np.random.default_rng(seed)
    defects = list(defects or [])
    n = int(density_per_cm2 * 1e4 * length_m * 2 * np.pi * radius_m)
    s = rng.uniform(0.0, length_m, n)
    th = rng.uniform(0.0, 360.0, n)
    a, b = radius_m * (1 + ovality / 2), radius_m * (1 - ovality / 2)
    phi = np.radians(th - ovality_axis_deg)
    rho = a * b / np.sqrt((b * np.cos(phi)) ** 2 + (a * np.sin(phi)) ** 2)
    keep = np.ones(n, dtype=bool)
    extra: list[FloatArray] = []
    for d in defects:
        ds, dth = s - d.chainage_m, _wrap_deg(th - d.clock_deg)
        if d.kind == "dent":
            rho -= d.depth_m * _bump(ds, d.length_m / 2) * _bump(dth, d.width / 2)
        elif d.kind == "obstacle":
            box = (np.abs(ds) < d.length_m / 2) & (np.abs(dth) < d.width / 2)
            rho = np.where(box, rho - d.depth_m, rho)
        elif d.kind == "deposit":
            inv = np.radians(_wrap_deg(th - 180.0))
            bed = (radius_m - d.depth_m) / np.maximum(np.cos(inv), 1e-9)
            on = (np.abs(ds) < d.length_m / 2) & (np.cos(inv) > 0) & (bed < rho)
            rho = np.where(on, bed, rho)
        elif d.kind == "joint_gap":
            rho = np.where(np.abs(ds) < d.length_m / 2, rho + d.depth_m, rho)
        elif d.kind == "junction":
            arc = np.radians(dth) * radius_m
            keep &= ds**2 + arc**2 > d.width**2
            m = int(density_per_cm2 * 1e4 * 2 * np.pi * d.width * 0.6)
            bt = rng.uniform(0, 2 * np.pi, m)
            out = rng.uniform(radius_m * 0.95, radius_m + 0.6, m)
            extra.append(
                np.stack(
                    [
                        d.chainage_m + d.width * np.cos(bt),
                        d.width * np.sin(bt),
                        out,
                        np.full(m, d.clock_deg),
                    ],
                    1,
                )
            )
    rho = rho + rng.normal(0.0, noise_m, n)
    out_mask = rng.random(n) < outlier_fraction
    rho = np.where(out_mask, rho + rng.uniform(-0.05, 0.05, n), rho)
    s, th, rho = s[keep], th[keep], rho[keep]
    angle = np.radians(bend_angle_deg)
    centre, t = _axis(s, bend_start_m, angle, bend_radius_m)
    up = np.tile([0.0, 0.0, 1.0], (len(s), 1))
    right = np.cross(t, up)
    cth, sth = np.cos(np.radians(th)), np.sin(np.radians(th))
    pts = centre + rho[:, None] * (cth[:, None] * up + sth[:, None] * right)
    for e in extra:
        # branch wall: axis through (s0, clock) pointing outward; e = [s, lateral, radial, clock]
        c0, t0 = _axis(e[:, 0], bend_start_m, angle, bend_radius_m)
        cl = np.radians(e[:, 3])
        radial = np.cos(cl)[:, None] * up[:1] + np.sin(cl)[:, None] * np.cross(t0, up[:1])
        side = np.cross(radial, t0)
        pts = np.concatenate(
            [
                pts,
                c0
                + e[:, 2:3] * radial
                + e[:, 1:2] * side
                + rng.normal(0, noise_m, (len(e), 1)) * t0,
            ]
        )
    s_pose = np.arange(0.0, max(length_m - 1.0 if travel_m is None else travel_m, 0.1), 0.05)
    c_pose, _ = _axis(s_pose, bend_start_m, angle, bend_radius_m)
    positions = c_pose - 0.6 * radius_m * np.array([0.0, 0.0, 1.0])
    pose_index = None
    if reach_m is not None:
        # a forward sensor: each point seen from a random pose 0.3 m … reach_m behind it
        s_all = np.concatenate([s, *[e[:, 0] for e in extra]])
        lo = np.searchsorted(s_pose, s_all - reach_m)
        hi = np.maximum(np.searchsorted(s_pose, s_all - 0.3), lo + 1)
        pose_index = np.minimum(
            lo + (rng.random(len(s_all)) * (hi - lo)).astype(np.int64), len(s_pose) - 1
        )
    return SyntheticPipe(
        point_pose_index=pose_index,
        points_map=pts,
        positions_map=positions,
        radius_m=radius_m,
        ovality=ovality,
        length_m=length_m,
        defects=defects,
        bend_start_m=bend_start_m,
        bend_angle_deg=bend_angle_deg,
        bend_radius_m=bend_radius_m,
    )
