"""The simulated pipe as an exact function: the wall radius r(s, φ) around a centerline.

The wall is the set of points at distance ``r(s, φ)`` from the axis point
``c(s)`` in the direction of clock angle φ (see :mod:`pipeslam.sim.centerline`).
``r`` is built from, in order:

* the piece's radius ``R(s)`` (constant, or linear along a reducer) and ovality
  ``r = R·(1 + o/2·cos 2(φ − φ_major))``;
* a joint's offset δ towards clock φ_o of the following pipe (to the next joint):
  ``r ← δ cos(φ − φ_o) + sqrt(r² − δ² sin²(φ − φ_o))`` (a circle shifted by δ);
* a joint's gap: ``r ← r + gap_depth`` over the gap width;
* a branch opening (T-junction): ``r ← R + branch_depth`` where the point lies
  within the branch radius of the branch axis (``Δs² + (R sin Δφ)² < R_b²``, ``cos Δφ > 0``);
* dents (raised cosine ``w(x) = ½(1 + cos πx)`` in both ``Δs/(L/2)`` and
  ``Δφ/(W/2)``) and obstacles (flat top over |x| < ½, cosine flanks): ``r ← r − d·w_s·w_φ``;
* deposits: the chord plane at height h(s) = d·w_s above the wall, ``r ← min(r, (r − h)/cos Δφ)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pipeslam.errors import ConfigError
from pipeslam.sim.centerline import Centerline
from pipeslam.sim.pipe_spec import (
    AnomalySpec,
    BendSpec,
    JointSpec,
    JunctionSpec,
    PipeSpec,
    ReducerSpec,
    StraightSpec,
    SurfaceSpec,
)

__all__ = ["Joint", "Pipe", "build_pipe"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class Joint:
    """A realised joint at station ``station_m`` (deflection and offset drawn already)."""

    station_m: float
    gap_m: float
    gap_depth_m: float
    deflection_deg: float
    deflection_clock_deg: float
    offset_m: float
    offset_clock_deg: float


def _bump(x: FloatArray, flat: float) -> FloatArray:
    """1 on |x| ≤ flat, raised-cosine to 0 at |x| = 1, 0 beyond."""
    a = np.clip((np.abs(x) - flat) / (1.0 - flat), 0.0, 1.0)
    return 0.5 * (1.0 + np.cos(np.pi * a))


def _wrap(angle: FloatArray) -> FloatArray:
    return (angle + np.pi) % (2 * np.pi) - np.pi


@dataclass
class Pipe:
    """The pipe: centerline, piece table, joints, openings, anomalies and surfaces.

    ``pieces`` rows: (s0, s1, R0, R1, ovality, φ_major rad, surface index).
    Stations are metres from the pipe start; clock angles radians inside.
    """

    centerline: Centerline
    pieces: FloatArray
    piece_kinds: list[str]
    piece_specs: list[Any]
    joints: list[Joint]
    anomalies: list[AnomalySpec]
    junctions: FloatArray  # rows (station, clock rad, branch radius, depth)
    surfaces: list[SurfaceSpec]
    end_wall_m: float | None
    features: FloatArray = field(init=False)  # rows (s_min, s_max, depth) of inward protrusions

    def __post_init__(self) -> None:
        rows = [(a.station_m - a.length_m / 2, a.station_m + a.length_m / 2, a.depth_m) for a in self.anomalies]
        rows += [(j.station_m - 0.02, j.station_m + 0.02, j.offset_m) for j in self.joints if j.offset_m > 0]
        self.features = np.asarray(rows, dtype=float).reshape(-1, 3)

    @property
    def length_m(self) -> float:
        return self.centerline.length

    def _piece_index(self, s: FloatArray) -> NDArray[np.int64]:
        idx = np.searchsorted(self.pieces[:, 0], s, side="right") - 1
        return np.clip(idx, 0, len(self.pieces) - 1).astype(np.int64)

    def nominal_radius(self, s: FloatArray) -> FloatArray:
        """R(s) (N,): the piece's radius without ovality, joints or anomalies."""
        s = np.asarray(s, dtype=float)
        p = self.pieces[self._piece_index(s)]
        f = np.clip((s - p[:, 0]) / (p[:, 1] - p[:, 0]), 0.0, 1.0)
        return p[:, 2] + f * (p[:, 3] - p[:, 2])

    def surface_index(self, s: FloatArray) -> NDArray[np.int64]:
        """Index into :attr:`surfaces` of the wall at stations ``s``."""
        return self.pieces[self._piece_index(s), 6].astype(np.int64)

    def radius(self, s: FloatArray, clock: FloatArray) -> FloatArray:
        """Wall radius r(s, φ) (N,) in metres at stations ``s`` (N,) and clock angles ``clock`` (N,) rad."""
        s = np.asarray(s, dtype=float)
        clock = np.asarray(clock, dtype=float)
        p = self.pieces[self._piece_index(s)]
        R = self.nominal_radius(s)
        r = R * (1.0 + 0.5 * p[:, 4] * np.cos(2.0 * (clock - p[:, 5])))
        if self.joints:
            js = np.array([j.station_m for j in self.joints])
            k = np.searchsorted(js, s, side="right") - 1
            has = k >= 0
            kk = np.clip(k, 0, None)
            delta = np.array([j.offset_m for j in self.joints])[kk] * has
            d_phi = clock - np.radians([j.offset_clock_deg for j in self.joints])[kk]
            r = delta * np.cos(d_phi) + np.sqrt(np.maximum(r**2 - (delta * np.sin(d_phi)) ** 2, 0.0))
            near = np.searchsorted(js, s)
            half = np.array([j.gap_m / 2 for j in self.joints])
            gap_depth = np.array([j.gap_depth_m for j in self.joints])
            for cand in (near - 1, near):  # the joints on either side of s
                exists = (cand >= 0) & (cand < len(js))
                c = np.clip(cand, 0, len(js) - 1)
                r = r + (exists & (np.abs(s - js[c]) < half[c])) * gap_depth[c]
        for st, clk, rb, depth in self.junctions:
            d_phi = _wrap(clock - clk)
            inside = ((s - st) ** 2 + (R * np.sin(d_phi)) ** 2 < rb**2) & (np.cos(d_phi) > 0)
            r = np.where(inside, R + depth, r)
        for a in self.anomalies:
            xs = (s - a.station_m) / (a.length_m / 2)
            if not np.any(np.abs(xs) < 1):
                continue
            d_phi = _wrap(clock - np.radians(a.clock_deg))
            if a.kind == "deposit":
                h = a.depth_m * _bump(xs, 0.6)
                cos_d = np.cos(d_phi)
                chord = np.where(cos_d > 1e-9, (r - h) / np.maximum(cos_d, 1e-9), np.inf)
                r = np.minimum(r, chord)
            else:
                flat = 0.5 if a.kind == "obstacle" else 0.0
                xp = d_phi / np.radians(a.width_deg / 2)
                r = r - a.depth_m * _bump(xs, flat) * _bump(xp, flat)
        return r


def _resize(spec: PipeSpec, length_m: float | None) -> list[Any]:
    """The pieces, with the last straight piece resized so the pipe is ``length_m`` long."""
    pieces = [p.model_copy() for p in spec.pieces]
    if length_m is None:
        return pieces
    lengths = [_piece_length(p) for p in pieces]
    straight = [i for i, p in enumerate(pieces) if isinstance(p, StraightSpec)]
    if not straight:
        raise ConfigError("length_m: the pipe has no straight piece to resize")
    last = straight[-1]
    new = length_m - (sum(lengths) - lengths[last])
    if new <= 0:
        # drop trailing pieces until the pipe fits, then cut the last straight one
        total = 0.0
        for i, (p, ln) in enumerate(zip(pieces, lengths, strict=True)):
            if total + ln >= length_m:
                if not isinstance(p, StraightSpec | JunctionSpec | ReducerSpec):
                    raise ConfigError(f"length_m={length_m}: the pipe would end inside a bend")
                pieces = [*pieces[:i], p.model_copy(update={"length_m": length_m - total})]
                return pieces
            total += ln
    pieces[last] = pieces[last].model_copy(update={"length_m": new})
    return pieces


def _piece_length(p: Any) -> float:
    if isinstance(p, BendSpec):
        return float(np.radians(p.angle_deg) * p.radius_m)
    return float(p.length_m)


def build_pipe(spec: PipeSpec, length_m: float | None = None) -> Pipe:
    """Realise a :class:`PipeSpec`: centerline segments, piece table, joints (seeded), openings.

    Raises :class:`ConfigError` for a bend tighter than the pipe radius.
    """
    rng = np.random.default_rng(spec.seed)
    pieces = _resize(spec, length_m)
    surfaces = [spec.surface]
    rows: list[tuple[float, ...]] = []
    joints: list[Joint] = []
    junctions: list[tuple[float, float, float, float]] = []
    radius = spec.diameter_m / 2
    s = 0.0

    def make_joint(station: float, js: JointSpec, draw: bool) -> Joint:
        defl = rng.uniform(0, js.deflection_deg) if draw else js.deflection_deg
        off = rng.uniform(0, js.offset_m) if draw else js.offset_m
        dclk = rng.uniform(0, 360) if draw else js.deflection_clock_deg
        oclk = rng.uniform(0, 360) if draw else js.offset_clock_deg
        return Joint(station, js.gap_m, js.gap_depth_m, float(defl), float(dclk), float(off), float(oclk))

    for i, p in enumerate(pieces):
        ln = _piece_length(p)
        r0 = radius
        if isinstance(p, ReducerSpec):
            radius = p.diameter_m / 2
        elif p.diameter_m is not None:
            radius = r0 = p.diameter_m / 2
        if p.surface is not None:
            surfaces.append(p.surface)
        surf = len(surfaces) - 1 if p.surface is not None else 0
        ovality = p.ovality if isinstance(p, StraightSpec) else 0.0
        major = np.radians(p.ovality_clock_deg) if isinstance(p, StraightSpec) else 0.0
        rows.append((s, s + ln, r0, radius, ovality, major, surf))
        if isinstance(p, BendSpec) and p.radius_m <= radius:
            raise ConfigError(f"pipe.pieces[{i}].radius_m: bend radius {p.radius_m} m must exceed the pipe radius {radius} m")
        if i > 0 and spec.joints_between_pieces:
            joints.append(make_joint(s, spec.joint, draw=False))
        if isinstance(p, StraightSpec) and p.joint_spacing_m:
            for st in np.arange(s + p.joint_spacing_m, s + ln - 1e-9, p.joint_spacing_m):
                joints.append(make_joint(float(st), p.joint, draw=True))
        if isinstance(p, JunctionSpec):
            junctions.append((s + ln / 2, np.radians(p.branch_clock_deg), p.branch_diameter_m / 2, p.branch_depth_m))
        s += ln
    total = s
    joints += [make_joint(j.station_m, j, draw=False) for j in spec.joints if 0 < j.station_m < total]
    joints.sort(key=lambda j: j.station_m)
    table = np.asarray(rows, dtype=float)

    slope = np.radians(spec.slope_deg)
    line = Centerline(np.zeros(3), np.array([np.cos(slope), 0.0, np.sin(slope)]))
    kinds = []
    for row, p in zip(table, pieces, strict=True):
        kinds.append(p.kind)
        if isinstance(p, BendSpec):
            line.append_arc(row[1] - row[0], p.radius_m, np.radians(p.direction_clock_deg))
            continue
        cursor = row[0]
        for j in joints:
            if not (row[0] < j.station_m < row[1]) or j.deflection_deg <= 0:
                continue
            ang = np.radians(j.deflection_deg)
            arc = max(j.gap_m, 1.5 * row[3] * ang)
            a0 = max(j.station_m - arc / 2, cursor)
            line.append_straight(a0 - cursor)
            line.append_arc(arc, arc / ang, np.radians(j.deflection_clock_deg))
            cursor = a0 + arc
        line.append_straight(max(row[1] - cursor, 1e-9))
    anomalies = [a for a in spec.anomalies if 0 < a.station_m < total]
    end_wall = total + spec.end.distance_m if spec.end.kind == "wall" else None
    return Pipe(
        centerline=line, pieces=table, piece_kinds=kinds, piece_specs=pieces, joints=joints,
        anomalies=anomalies, junctions=np.asarray(junctions, dtype=float).reshape(-1, 4),
        surfaces=surfaces, end_wall_m=end_wall,
    )
