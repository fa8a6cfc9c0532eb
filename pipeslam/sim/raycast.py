"""Vectorised ray casting against the exact pipe wall.

A ray ``p(t) = o + t·d`` (|d| = 1) from inside the pipe hits the wall at the
first root of ``f(t) = ρ(p(t)) − r(s(p(t)), φ(p(t)))`` (ρ the distance from the
axis, r the wall radius of :class:`~pipeslam.sim.pipe.Pipe`).  The root is
found by a safeguarded fixed point: from the current point, the closed-form
hit of the *local* cylinder (axis through the nearest axis point along the
local tangent, radius r) gives the next t; every evaluation narrows a bracket
[lo, hi] with f(lo) < 0 < f(hi), and a step that leaves the bracket becomes a
bisection.  Rays whose path crosses an inward protrusion (dent, obstacle,
deposit, offset joint) are also sampled across it, and an earlier sign change
found there is bisected, so thin features occlude what lies behind them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pipeslam.sim.centerline import CenterlineProjection
from pipeslam.sim.pipe import Pipe

__all__ = ["RayHits", "cast_rays"]

FloatArray = NDArray[np.float64]
_TOL = 1e-9
_BRACKET = 1e-8
_ITER = 40


@dataclass(frozen=True, slots=True)
class RayHits:
    """Where rays hit the wall (arrays over the N rays; NaN/−1 for a miss).

    ``range_m`` (N,) distance along the ray; ``points`` (N, 3) in the world frame;
    ``s`` station, ``clock`` rad; ``cos_incidence`` |d·n| with the wall normal
    approximated by the radial direction (the end wall's normal there);
    ``surface`` index into ``pipe.surfaces`` (−1 for a miss); ``segment`` the
    centerline segment (a warm start for the next cast).
    """

    range_m: FloatArray
    points: FloatArray
    s: FloatArray
    clock: FloatArray
    cos_incidence: FloatArray
    surface: NDArray[np.int64]
    segment: NDArray[np.int64]

    @property
    def hit(self) -> NDArray[np.bool_]:
        return np.isfinite(self.range_m)


def _evaluate(pipe: Pipe, p: FloatArray, guess: NDArray[np.int64]) -> tuple:
    proj = pipe.centerline.project(p, guess)
    r = pipe.radius(proj.s, proj.clock)
    return proj, r, proj.rho - r


def _cylinder_step(p: FloatArray, d: FloatArray, axis: FloatArray, tangent: FloatArray,
                   r: FloatArray, inside: NDArray[np.bool_]) -> FloatArray:
    """Signed distance along d from p to the local cylinder (NaN where the line misses it)."""
    w = p - axis
    w_perp = w - np.einsum("ij,ij->i", w, tangent)[:, None] * tangent
    d_perp = d - np.einsum("ij,ij->i", d, tangent)[:, None] * tangent
    a = np.einsum("ij,ij->i", d_perp, d_perp)
    b = 2.0 * np.einsum("ij,ij->i", w_perp, d_perp)
    c = np.einsum("ij,ij->i", w_perp, w_perp) - r**2
    disc = b**2 - 4.0 * a * c
    with np.errstate(invalid="ignore", divide="ignore"):
        root = np.sqrt(disc)
        # inside: the positive root; outside: the larger root (the wall just behind or ahead)
        step = (-b + root) / (2.0 * a)
    return np.where((a > 1e-15) & (disc >= 0) | inside, step, np.nan)


def cast_rays(pipe: Pipe, origins: FloatArray, directions: FloatArray, max_range_m: float,
              guess: NDArray[np.int64] | None = None) -> RayHits:
    """Cast rays from ``origins`` (N, 3) along unit ``directions`` (N, 3), both in the world frame.

    Returns the first wall hit within ``max_range_m`` of each ray (or of the
    end wall, when the pipe has one); rays that leave the pipe through an open
    end or travel farther than ``max_range_m`` miss.  ``guess`` (N,) centerline
    segments near the origins speed up the search (default: found from the first origin).
    """
    o = np.asarray(origins, dtype=float)
    d = np.asarray(directions, dtype=float)
    n = len(o)
    if guess is None:  # walk the chain once, from the first origin, then start every ray there
        first = pipe.centerline.project(o[:1]).segment
        guess = np.full(n, first[0] if n else 0, dtype=np.int64)
    proj0 = pipe.centerline.project(o, guess)
    seg = proj0.segment.copy()
    r0 = pipe.radius(proj0.s, proj0.clock)
    inside = np.ones(n, dtype=bool)
    t = _cylinder_step(o, d, proj0.axis, proj0.tangent, r0, inside)  # the local cylinder's hit
    t = np.where(np.isfinite(t) & (t > 0), np.minimum(t, max_range_m), max_range_m)
    lo, hi = np.zeros(n), np.full(n, np.inf)
    f_lo, f_hi = np.full(n, -1.0), np.full(n, 1.0)
    side = np.zeros(n, dtype=np.int8)  # which end moved last (Illinois false position)
    done = np.zeros(n, dtype=bool)
    hit = np.zeros(n, dtype=bool)
    for it in range(_ITER):
        act = np.flatnonzero(~done)
        if act.size == 0:
            break
        p = o[act] + t[act, None] * d[act]
        proj, r, f = _evaluate(pipe, p, seg[act])
        seg[act] = proj.segment
        escaped = proj.outside & ~np.isfinite(hi[act])
        f = np.where(proj.outside, -1.0, f)
        neg, pos = f < 0, f > 0
        # Illinois: halve the stale end's value when the same end moves twice
        f_hi[act] = np.where(neg & (side[act] == -1), 0.5 * f_hi[act], f_hi[act])
        f_lo[act] = np.where(pos & (side[act] == 1), 0.5 * f_lo[act], f_lo[act])
        lo[act], f_lo[act] = np.where(neg, t[act], lo[act]), np.where(neg, f, f_lo[act])
        hi[act], f_hi[act] = np.where(pos, t[act], hi[act]), np.where(pos, f, f_hi[act])
        side[act] = np.where(neg, -1, np.where(pos, 1, 0))
        conv = ((np.abs(f) < _TOL) | (hi[act] - lo[act] < _BRACKET)) & ~proj.outside
        beyond = neg & (t[act] >= max_range_m)
        stop = conv | escaped | beyond
        done[act[stop]] = True
        hit[act[conv]] = True
        new = t[act] + _cylinder_step(p, d[act], proj.axis, proj.tangent, r, neg)
        bracketed = np.isfinite(hi[act])
        if it >= 10:
            done[act[bracketed]] = True
        with np.errstate(invalid="ignore", divide="ignore"):
            secant = lo[act] - f_lo[act] * (hi[act] - lo[act]) / (f_hi[act] - f_lo[act])
        use_secant = bracketed & (it >= 3)
        new = np.where(use_secant, secant, new)
        bad = ~np.isfinite(new) | (new <= lo[act]) | (new >= hi[act])
        bisect = 0.5 * (lo[act] + hi[act])
        new = np.where(bad, np.where(bracketed, bisect, max_range_m), np.minimum(new, max_range_m))
        t[act] = np.where(stop, t[act], new)
    rest = np.flatnonzero(~hit & np.isfinite(hi))
    if rest.size:
        t[rest] = _multisect(pipe, o[rest], d[rest], seg[rest], lo[rest], hi[rest])
        hit[rest] = True
    _first_crossing(pipe, o, d, proj0, t, hit, seg)
    return _finish(pipe, o, d, t, hit, seg, max_range_m)


def _first_crossing(pipe: Pipe, o: FloatArray, d: FloatArray, proj0: CenterlineProjection,
                    t: FloatArray, hit: NDArray[np.bool_], seg: NDArray[np.int64]) -> None:
    """Sample rays across inward protrusions; resolve an earlier sign change (updates t, hit in place).

    On the origin's local cylinder the ray's station is s(t) ≈ s0 + t·(d·τ) and
    its distance from the axis ρ(t)² = |w⊥|² + 2t w⊥·d⊥ + t²|d⊥|²; a ray is
    sampled at 9 stations across each protrusion it passes before its hit, where
    it comes within the protrusion's depth (plus a quarter radius) of the wall.
    """
    if len(pipe.features) == 0:
        return
    rate = np.einsum("ij,ij->i", d, proj0.tangent)
    d_perp = d - rate[:, None] * proj0.tangent
    ww = np.einsum("ij,ij->i", proj0.radial, proj0.radial)
    wd = np.einsum("ij,ij->i", proj0.radial, d_perp)
    dd = np.einsum("ij,ij->i", d_perp, d_perp)
    s_end = proj0.s + t * rate
    ray_ids, ts_all = [], []
    for s_min, s_max, depth in pipe.features:
        rel = np.flatnonzero((s_end > s_min) & (proj0.s < s_max) & (rate > 1e-9))
        if rel.size == 0:
            continue
        s_k = np.linspace(s_min, s_max, 9)
        radius = pipe.nominal_radius(s_k)
        floor = radius - depth - 0.25 * float(radius.min())  # deeper than this the ray is far from the wall
        ts = (s_k[None, :] - proj0.s[rel, None]) / rate[rel, None]
        rho2 = ww[rel, None] + 2 * ts * wd[rel, None] + ts**2 * dd[rel, None]
        keep = (ts > 0) & (ts < t[rel, None]) & (rho2 > np.maximum(floor, 0.0) ** 2)
        rows, cols = np.nonzero(keep)
        ray_ids.append(rel[rows])
        ts_all.append(ts[rows, cols])
    if not ray_ids or sum(len(r) for r in ray_ids) == 0:
        return
    ray = np.concatenate(ray_ids)
    ts = np.concatenate(ts_all)
    _, _, f = _evaluate(pipe, o[ray] + ts[:, None] * d[ray], seg[ray])
    first_pos = np.full(len(o), np.inf)
    np.minimum.at(first_pos, ray[f > 0], ts[f > 0])
    rays = np.flatnonzero(np.isfinite(first_pos))
    if rays.size == 0:
        return
    last_neg = np.zeros(len(o))
    before = (f < 0) & (ts < first_pos[ray])
    np.maximum.at(last_neg, ray[before], ts[before])
    t[rays] = _multisect(pipe, o[rays], d[rays], seg[rays], last_neg[rays], first_pos[rays])
    hit[rays] = True


def _multisect(pipe: Pipe, o: FloatArray, d: FloatArray, seg: NDArray[np.int64],
               lo: FloatArray, hi: FloatArray, k: int = 15) -> FloatArray:
    """First root in brackets f(lo) < 0 < f(hi): k interior samples per round keep the first sign change."""
    frac = np.arange(1, k + 1) / (k + 1)
    lo, hi = lo.copy(), hi.copy()
    while np.any(hi - lo > _BRACKET):
        ts = lo[:, None] + (hi - lo)[:, None] * frac
        p = (o[:, None, :] + ts[..., None] * d[:, None, :]).reshape(-1, 3)
        _, _, f = _evaluate(pipe, p, np.repeat(seg, k))
        pos = f.reshape(-1, k) >= 0
        first = np.where(pos.any(axis=1), pos.argmax(axis=1), k)
        rows = np.arange(len(lo))
        lo_new = np.where(first > 0, ts[rows, np.maximum(first - 1, 0)], lo)
        hi = np.where(first < k, ts[rows, np.minimum(first, k - 1)], hi)
        lo = lo_new
    return 0.5 * (lo + hi)


def _finish(pipe: Pipe, o: FloatArray, d: FloatArray, t: FloatArray, hit: NDArray[np.bool_],
            seg: NDArray[np.int64], max_range_m: float) -> RayHits:
    rng = np.where(hit, t, np.inf)
    wall = np.zeros(len(o), dtype=bool)
    denom = np.zeros(len(o))
    if pipe.end_wall_m is not None:
        c, tan, _, _ = pipe.centerline.frame(np.array([pipe.end_wall_m]))
        denom = d @ tan[0]
        with np.errstate(divide="ignore", invalid="ignore"):
            t_wall = ((c[0] - o) @ tan[0]) / denom
        wall = (denom > 1e-9) & (t_wall > 0) & (t_wall < rng)
        rng = np.where(wall, t_wall, rng)
    ok = np.isfinite(rng) & (rng <= max_range_m)
    rng = np.where(ok, rng, np.nan)
    points = o + np.where(ok, rng, 0.0)[:, None] * d
    proj = pipe.centerline.project(points, seg)
    with np.errstate(invalid="ignore", divide="ignore"):
        cos_pipe = np.abs(np.einsum("ij,ij->i", proj.radial, d)) / proj.rho
    cos_inc = np.where(wall, np.abs(denom), cos_pipe)
    surface = np.where(wall, 0, pipe.surface_index(proj.s))
    return RayHits(
        range_m=rng, points=np.where(ok[:, None], points, np.nan),
        s=np.where(ok, proj.s, np.nan), clock=np.where(ok, proj.clock, np.nan),
        cos_incidence=np.where(ok, cos_inc, np.nan), surface=np.where(ok, surface, -1),
        segment=proj.segment,
    )
