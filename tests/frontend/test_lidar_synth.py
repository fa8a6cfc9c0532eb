"""A small MID-70-like LiDAR simulator for the front-end tests (and its own checks).

Pipes are unions of pieces given by signed distances (positive inside the
free space): capped cylinders, torus sections for bends, boxes for the room
behind an open end; debris is subtracted.  Rays are sphere-traced, which is
safe for such unions (the step ``max_k sdf_k`` never crosses a boundary).
Ray directions fill a 70.4° cone quasi-randomly in time order, as the
MID-70's rosette does.  Other test modules import these helpers.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from pipeslam.geometry import make_transform, matrix_from_rpy, transform_points
from pipeslam.types import LidarScan

Sdf = Callable[[np.ndarray], np.ndarray]


def capped_cylinder(p0, direction, radius, length) -> Sdf:
    p0 = np.asarray(p0, float)
    d = np.asarray(direction, float) / np.linalg.norm(direction)

    def sdf(p):
        rel = p - p0
        s = rel @ d
        rho = np.linalg.norm(rel - s[:, None] * d, axis=1)
        return np.minimum(radius - rho, np.minimum(s, length - s))

    return sdf


def torus_section(center, normal, start_dir, bend_radius, radius, angle_rad) -> Sdf:
    c = np.asarray(center, float)
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    u0 = np.asarray(start_dir, float) / np.linalg.norm(start_dir)
    w0 = np.cross(n, u0)
    u1 = np.cos(angle_rad) * u0 + np.sin(angle_rad) * w0
    w1 = np.cross(n, u1)

    def sdf(p):
        rel = p - c
        h = rel @ n
        planar = rel - h[:, None] * n
        q = np.hypot(np.linalg.norm(planar, axis=1) - bend_radius, h)
        wedge = np.minimum(rel @ w0, -(rel @ w1))
        return np.minimum(radius - q, wedge + 1e-3)

    return sdf


def box(lo, hi) -> Sdf:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)

    def sdf(p):
        return np.min(np.minimum(p - lo, hi - p), axis=1)

    return sdf


def sphere_obstacle(center, radius) -> Sdf:
    c = np.asarray(center, float)
    return lambda p: np.linalg.norm(p - c, axis=1) - radius


@dataclass
class World:
    pieces: list[Sdf]
    obstacles: list[Sdf] = field(default_factory=list)

    def sdf(self, p: np.ndarray) -> np.ndarray:
        d = np.max(np.stack([f(p) for f in self.pieces]), axis=0)
        for f in self.obstacles:
            d = np.minimum(d, f(p))
        return d

    def raycast(self, origins, dirs, max_range=30.0, eps=1e-5, iters=400):
        t = np.zeros(len(dirs))
        active = np.ones(len(dirs), bool)
        for _ in range(iters):
            idx = np.flatnonzero(active)
            if idx.size == 0:
                break
            step = self.sdf(origins[idx] + t[idx, None] * dirs[idx])
            t[idx] += np.maximum(step, 0.0)
            done = (step < eps) | (t[idx] > max_range)
            active[idx[done]] = False
        hit = ~active & (t <= max_range)
        return np.where(hit, t, np.nan)


def straight_pipe(radius=0.3, start=-2.0, length=20.0, joints=(), gap_depth=0.02, gap_width=0.03):
    pieces = [capped_cylinder([start, 0, 0], [1, 0, 0], radius, length)]
    for x in joints:
        pieces.append(
            capped_cylinder([x - gap_width / 2, 0, 0], [1, 0, 0], radius + gap_depth, gap_width)
        )
    return World(pieces)


def bend_pipe(radius=0.3, straight_m=1.5, bend_radius=0.9, angle_deg=90.0, after_m=10.0):
    a = np.radians(angle_deg)
    center = np.array([straight_m, bend_radius, 0.0])
    end = center + bend_radius * np.array([np.sin(a), -np.cos(a), 0.0])
    out_dir = np.array([np.cos(a), np.sin(a), 0.0])
    return World(
        [
            capped_cylinder([-2.0, 0, 0], [1, 0, 0], radius, straight_m + 2.0),
            torus_section(center, [0, 0, 1], [0, -1, 0], bend_radius, radius, a),
            capped_cylinder(end, out_dir, radius, after_m),
        ]
    )


def open_end_pipe(radius=0.3, end_x=1.8, wall_x=3.0, half_width=5.0):
    """A pipe ending at ``end_x`` in a room whose far wall is at ``wall_x`` (out of range if far)."""
    return World(
        [
            capped_cylinder([-2.0, 0, 0], [1, 0, 0], radius, end_x + 2.0),
            box([end_x - 1e-3, -half_width, -half_width], [wall_x, half_width, half_width]),
        ]
    )


def cone_directions(k: np.ndarray, half_fov_deg=35.2) -> np.ndarray:
    """Unit rays (N, 3), x boresight, quasi-uniform in solid angle over the cone (R2 sequence)."""
    u = np.mod(k * 0.7548776662466927, 1.0)
    v = np.mod(k * 0.5698402909980532, 1.0)
    cos_rho = 1.0 - u * (1.0 - np.cos(np.radians(half_fov_deg)))
    sin_rho = np.sqrt(1.0 - cos_rho**2)
    phi = 2 * np.pi * v
    return np.column_stack([cos_rho, sin_rho * np.cos(phi), sin_rho * np.sin(phi)])


def pose_fn(speed=0.05, yaw_rate=0.0, lateral_amp=0.0, lateral_hz=0.5, x0=0.0):
    """``T_world_base(t_ns)`` (K, 4, 4): travel along x with optional yaw rate and lateral sway."""

    def poses(t_ns):
        t = np.asarray(t_ns, dtype=np.int64) * 1e-9
        yaw = yaw_rate * t
        y = lateral_amp * np.sin(2 * np.pi * lateral_hz * t)
        xyz = np.column_stack([x0 + speed * t, y, 0.02 * y])
        rpy = np.column_stack([0.1 * yaw, np.zeros_like(t), yaw])
        return make_transform(matrix_from_rpy(rpy), xyz)

    return poses


T_BASE_LIDAR = make_transform(matrix_from_rpy(np.radians([0.0, 4.0, 1.0])), [0.12, 0.0, 0.04])


def simulate_scans(
    world,
    poses,
    n_frames,
    *,
    t0_ns=0,
    rate_hz=10.0,
    points_per_frame=3000,
    range_sigma=0.002,
    T_base_lidar=T_BASE_LIDAR,
    seed=0,
    max_range=30.0,
):
    """LidarScans (lidar frame) as a moving sensor sees ``world``; per-point times across each frame."""
    rng = np.random.default_rng(seed)
    period_ns = int(1e9 / rate_hz)
    scans = []
    for f in range(n_frames):
        first = (t0_ns // period_ns + f) * points_per_frame  # the pattern runs on with time
        k = np.arange(first, first + points_per_frame)
        offsets = (np.arange(points_per_frame) * period_ns // points_per_frame).astype(np.int64)
        t_frame = t0_ns + f * period_ns
        T_wl = poses(t_frame + offsets) @ T_base_lidar
        d_l = cone_directions(k.astype(float))
        d_w = np.einsum("nij,nj->ni", T_wl[:, :3, :3], d_l)
        ranges = world.raycast(T_wl[:, :3, 3], d_w, max_range=max_range)
        ok = np.isfinite(ranges)
        ranges = ranges + rng.normal(0.0, range_sigma, ranges.shape)
        pts = d_l * ranges[:, None]
        scans.append(
            LidarScan(
                t_ns=t_frame,
                points=pts[ok],
                point_offset_ns=offsets[ok],
                tag=np.zeros(int(ok.sum()), np.uint8),
                reflectivity=np.full(int(ok.sum()), 50.0, np.float32),
            )
        )
    return scans


def cylinder_residual(points_world, radius, axis_point=(0, 0, 0), axis_dir=(1, 0, 0)):
    d = np.asarray(axis_dir, float) / np.linalg.norm(axis_dir)
    rel = points_world - np.asarray(axis_point, float)
    rho = np.linalg.norm(rel - (rel @ d)[:, None] * d, axis=1)
    return rho - radius


# --- checks of the simulator itself ---------------------------------------------------------


def test_straight_pipe_hits_lie_on_the_wall():
    world = straight_pipe(radius=0.25)
    poses = pose_fn(speed=0.0)
    scan = simulate_scans(world, poses, 1, range_sigma=0.0, points_per_frame=2000)[0]
    pts_w = transform_points(poses(np.array([0]))[0] @ T_BASE_LIDAR, scan.points)
    beyond_cap = pts_w[:, 0] > 17.9
    res = cylinder_residual(pts_w[~beyond_cap], 0.25)
    assert len(scan) > 1500
    np.testing.assert_allclose(res, 0.0, atol=1e-4)


def test_cone_directions_are_unit_and_inside_the_fov():
    d = cone_directions(np.arange(5000.0))
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-12)
    angle = np.degrees(np.arccos(d[:, 0]))
    assert angle.max() <= 35.2 + 1e-9
    # uniform in solid angle: half the rays inside the cone of half the solid angle
    half = np.degrees(np.arccos(1 - 0.5 * (1 - np.cos(np.radians(35.2)))))
    assert abs(np.mean(angle < half) - 0.5) < 0.02
