"""Wall anomalies from the unrolled deviation grid (chainage × clock).

Cells of the smoothed grid (see :mod:`pipeslam.analysis.deviation`) further
than a low threshold from the clean wall are joined into connected components
(8-connected, wrapping around the clock); a component is kept when its peak
passes the detection threshold ``max(detect_depth_m, noise_factor · σ̂)``,
σ̂ being the robust (1.4826·MAD) spread of all smoothed cells.  The low
threshold is ``max(region_factor · σ̂, detect_depth_m / 2)``.

Inward components (positive deviation) are classified as

- ``end``: a ring of ≥ 300° at the far end of the data (a pipe end / cap, or
  the far wall of a manhole), at the end of the surveyed wall or where the
  component starts, whichever comes first;
- ``deposit``: at least ``deposit_min_length_m`` long, centred within
  ``deposit_clock_tolerance_deg`` of the invert (180°);
- ``obstacle``: steep-sided — the largest wall slope through its peak (the
  difference of neighbouring cells of the median-filtered grid over their
  spacing, along the axis and around the clock, arc length R·Δθ) is at least
  ``obstacle_min_slope`` (1 = 45°): a box, a root, a stone standing on the
  wall rises abruptly;
- ``dent``: otherwise (the wall itself pushed in: a smooth depression whose
  flanks are gentle), at most ``dent_max_width_deg`` wide (a wider smooth
  inward bulge deforms the whole section: the profile's ovality reports it).

Components other than an end that reach into the first or last half profile
step of the survey are edges of the data, not features.  Outward components
(negative deviation, or holes in the data inside the surveyed span) narrow
along the axis (≤ ``joint_max_length_m``) and wide around
(≥ ``joint_min_width_deg``) are joints: masked here, reported by
:mod:`pipeslam.analysis.joints` (which resolves bands narrower than a cell).
Other outward components are a ``junction`` when at least ``junction_min_width_deg`` wide, at least
``junction_min_length_m`` long and ``junction_min_depth_m`` deep or open.
Depth is the mean of the cell medians over the component's top (smoothed
value ≥ 95 % of the peak); for a dent the crest of a quadric fitted to the
wall points themselves around its deepest point when they are given
(:func:`pipeslam.analysis.peaks.dome_peak`; cells average the crest away),
else to the cell medians; for a deposit the median along its deepest line.  Position is
the peak-weighted centroid (dents, obstacles) or the middle of the extent
(the rest).  Outward depths are negative.  An inward component whose depth
estimate falls below ``detect_depth_m``, or that holds too few points to be
significant (see :func:`detect_wall_anomalies`), is noise and is dropped.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import binary_dilation, label
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from pipeslam.analysis.deviation import WallGrid
from pipeslam.analysis.peaks import dome_peak, quadric_crest, quadric_design
from pipeslam.config import AnalysisConfig

__all__ = [
    "Anomaly",
    "WallPoints",
    "detect_wall_anomalies",
    "label_wrapped",
    "robust_sigma",
    "survey_rows",
    "survey_span",
    "within_bend",
]

FloatArray = NDArray[np.floating[Any]]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]


@dataclass(frozen=True, slots=True)
class Anomaly:
    """One finding: kind, middle chainage (m), clock (deg), depth (m, + into the pipe), extent."""

    kind: str
    chainage_m: float
    clock_deg: float
    depth_m: float
    length_m: float
    width_deg: float
    start_m: float
    end_m: float
    details: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, object]:
        """The report.json record (contract keys first)."""
        return {
            "kind": self.kind,
            "chainage_m": self.chainage_m,
            "clock_deg": self.clock_deg,
            "depth_m": self.depth_m,
            "length_m": self.length_m,
            "width_deg": self.width_deg,
            "start_m": self.start_m,
            "end_m": self.end_m,
            **self.details,
        }


@dataclass(frozen=True, slots=True)
class WallPoints:
    """The map points on the unrolled wall: chainage (m), clock (deg), deviation (m, + inward), (N,) each."""

    chainage_m: FloatArray
    clock_deg: FloatArray
    deviation_m: FloatArray


def label_wrapped(mask: BoolArray) -> tuple[IntArray, int]:
    """8-connected labels of a (S, C) mask whose columns wrap around (clock); 0 = background."""
    lab, n = label(mask, structure=np.ones((3, 3), dtype=bool))
    if n == 0:
        return lab.astype(np.int64), 0
    a, b = lab[:, 0], lab[:, -1]
    pairs = [np.stack([a, b], 1), np.stack([a[:-1], b[1:]], 1), np.stack([a[1:], b[:-1]], 1)]
    p = np.concatenate(pairs)
    p = p[(p[:, 0] > 0) & (p[:, 1] > 0)]
    graph = coo_matrix((np.ones(len(p)), (p[:, 0], p[:, 1])), shape=(n + 1, n + 1))
    _, comp = connected_components(graph, directed=False)
    remap = np.unique(comp[1:], return_inverse=True)[1] + 1
    new = np.concatenate([[0], remap])
    return new[lab].astype(np.int64), int(remap.max()) if len(remap) else 0


def survey_rows(grid: WallGrid, seen: float = 0.1, full: float = 0.5) -> tuple[int, int]:
    """First and last row (inclusive) of the surveyed wall; (0, 0) if none.

    The survey is the longest run of rows whose wall is seen over at least
    ``seen`` of the clock (occupied cells), trimmed at both ends to the
    first and last row seen over at least ``full``.  A stretch seen only in
    part (the inner side of an elbow hidden from a ring sensor) stays inside
    the survey; only rows with (almost) no wall end it.
    """
    occupancy = np.mean(grid.count > 0, axis=1)
    runs, n = label(occupancy >= seen)
    if n == 0:
        return 0, 0
    longest = int(np.argmax(np.bincount(runs.ravel())[1:])) + 1
    rows = np.flatnonzero((runs == longest) & (occupancy >= full))
    if rows.size == 0:
        return 0, 0
    return int(rows[0]), int(rows[-1])


def survey_span(grid: WallGrid) -> tuple[float, float]:
    """Chainage (m) where the surveyed wall begins and ends (see :func:`survey_rows`)."""
    first, last = survey_rows(grid)
    return grid.s0_m + first * grid.step_m, grid.s0_m + (last + 1) * grid.step_m


def _circular_mean_deg(angles_deg: FloatArray, weights: FloatArray) -> float:
    a = np.radians(angles_deg)
    return float(
        np.degrees(np.arctan2((weights * np.sin(a)).sum(), (weights * np.cos(a)).sum())) % 360.0
    )


def _wrap(a: FloatArray) -> FloatArray:
    return (a + 180.0) % 360.0 - 180.0


def robust_sigma(values: FloatArray) -> float:
    """1.4826 × the median absolute deviation of the finite values (0 if none)."""
    v = values[np.isfinite(values)]
    return float(1.4826 * np.median(np.abs(v - np.median(v)))) if v.size else 0.0


def _component(
    grid: WallGrid, rows: IntArray, cols: IntArray, value: FloatArray, raw: FloatArray
) -> dict[str, float]:
    """Extent, peak, top depth and centroid of one component.

    ``value`` is the smoothed grid and ``raw`` the cell medians at the
    component's cells, signed so that positive is the side of interest.
    """
    clock = (cols + 0.5) * grid.clock_step_deg
    peak = float(np.max(value))
    w = np.clip(value, 0.0, None)
    centre = _circular_mean_deg(clock, w + 1e-12)
    rel = _wrap(clock - centre)
    top = (value >= 0.95 * peak) & np.isfinite(raw)
    half = value >= 0.5 * peak if peak > 0 else np.ones(len(value), dtype=bool)
    s_cells = grid.s0_m + (rows + 0.5) * grid.step_m
    return {
        "start": grid.s0_m + rows.min() * grid.step_m,
        "end": grid.s0_m + (rows.max() + 1) * grid.step_m,
        "width": min(float(rel.max() - rel.min()) + grid.clock_step_deg, 360.0),
        "peak": peak,
        "top": float(np.mean(raw[top])) if np.any(top) else peak,
        "quadric": _quadric_peak(rows, cols, value, raw, grid.deviation_m.shape[1]),
        "s_peak": float(np.average(s_cells[half], weights=w[half] + 1e-12)),
        "clock": _circular_mean_deg(clock[half], w[half] + 1e-12),
        "clock_mid": (centre + 0.5 * (rel.max() + rel.min())) % 360.0,
        "cells": float(len(rows)),
    }


def _quadric_peak(
    rows: IntArray, cols: IntArray, value: FloatArray, raw: FloatArray, n_cols: int
) -> float:
    """Peak of a quadric z = c₀ + c₁x + c₂y + c₃x² + c₄y² + c₅xy fitted to the cell medians within ±3 cells of the smoothed maximum that are at least 70 % of it (NaN if ill-posed)."""
    k = int(np.argmax(value))
    x = (rows - rows[k]).astype(float)
    y = ((cols - cols[k] + n_cols // 2) % n_cols - n_cols // 2).astype(float)
    use = (np.abs(x) <= 3) & (np.abs(y) <= 3) & (value >= 0.7 * value[k]) & np.isfinite(raw)
    if np.count_nonzero(use) < 9:
        return float("nan")
    c, *_ = np.linalg.lstsq(quadric_design(x[use], y[use]), raw[use], rcond=None)
    crest = quadric_crest(c)
    if crest is None or abs(crest[1]) > 3 or abs(crest[2]) > 3:
        return float("nan")
    return crest[0]


def _points_peak(
    grid: WallGrid,
    rows: IntArray,
    cols: IntArray,
    value: FloatArray,
    points: WallPoints,
    cell: IntArray,
) -> float:
    """Dent depth (m) from the wall points in the component's cells at or above half its
    smoothed peak (:func:`~pipeslam.analysis.peaks.dome_peak`); ``cell`` (N,) is each
    point's flat grid cell (row · C + column). NaN if the dome fit fails."""
    n_c = grid.deviation_m.shape[1]
    region = np.zeros(grid.deviation_m.size + 1, dtype=bool)  # the last: no cell
    half = value >= 0.5 * float(np.max(value))
    region[rows[half] * n_c + cols[half]] = True
    sel = np.flatnonzero(region[cell])
    k = int(np.argmax(value))
    s_c = grid.s0_m + (rows[k] + 0.5) * grid.step_m
    c_c = (cols[k] + 0.5) * grid.clock_step_deg
    x = (points.chainage_m[sel] - s_c) / grid.step_m
    y = _wrap(points.clock_deg[sel] - c_c) / grid.clock_step_deg
    return dome_peak(x, y, points.deviation_m[sel])[0]


def _point_cells(grid: WallGrid, points: WallPoints) -> IntArray:
    """Flat grid cell (row · C + column) of each point; S · C for one outside the grid or without deviation."""
    n_s, n_c = grid.deviation_m.shape
    i = np.floor((points.chainage_m - grid.s0_m) / grid.step_m)
    j = np.floor(points.clock_deg / grid.clock_step_deg) % n_c
    ok = (i >= 0) & (i < n_s) & np.isfinite(points.deviation_m) & np.isfinite(j)
    return np.where(ok, i * n_c + j, n_s * n_c).astype(np.int64)


def _bed_depth(grid: WallGrid, rows: IntArray, cols: IntArray, clock_deg: float) -> float:
    """Median cell value along the bed's deepest line: the columns within one cell of
    ``clock_deg`` over the middle half of the component's length (no selection bias)."""
    centre = (rows.min() + rows.max()) / 2
    near = np.abs(_wrap((cols + 0.5) * grid.clock_step_deg - clock_deg)) <= grid.clock_step_deg
    middle = np.abs(rows - centre) <= max((rows.max() - rows.min()) / 4, 1)
    values = grid.deviation_m[rows[near & middle], cols[near & middle]]
    values = values[np.isfinite(values)]
    return float(np.median(values)) if values.size else float("nan")


def _flank_slope(
    grid: WallGrid, rows: IntArray, cols: IntArray, value: FloatArray, radius_m: float
) -> float:
    """Steepest wall slope (m/m) on the row and column of the component's smoothed peak.

    Largest |difference| of neighbouring finite cells of ``grid.sharp_m``
    over the component's extent plus one cell on either side, divided by
    the cell spacing: ``grid.step_m`` along the axis, ``radius_m · Δθ``
    around the clock.  NaN if no two neighbouring cells are finite.
    """
    n_s, n_c = grid.sharp_m.shape
    k = int(np.argmax(value))
    i, j = int(rows[k]), int(cols[k])
    half_c = int(np.max(np.abs((cols - j + n_c // 2) % n_c - n_c // 2))) + 1
    around = grid.sharp_m[i, (j + np.arange(-half_c, half_c + 1)) % n_c]
    along = grid.sharp_m[max(int(rows.min()) - 1, 0) : min(int(rows.max()) + 2, n_s), j]
    steps = [
        np.abs(np.diff(around)) / (radius_m * np.radians(grid.clock_step_deg)),
        np.abs(np.diff(along)) / grid.step_m,
    ]
    slopes = np.concatenate(steps)
    slopes = slopes[np.isfinite(slopes)]
    return float(slopes.max()) if slopes.size else float("nan")


def within_bend(s_m: float, bends: Sequence[Anomaly]) -> bool:
    """Whether chainage ``s_m`` lies within a bend widened by half its length on either side."""
    return any(b.start_m - 0.5 * b.length_m <= s_m <= b.end_m + 0.5 * b.length_m for b in bends)


def detect_wall_anomalies(
    grid: WallGrid,
    cfg: AnalysisConfig,
    point_sigma_m: float,
    bends: Sequence[Anomaly] = (),
    radius_m: float = float("nan"),
    points: WallPoints | None = None,
) -> tuple[list[Anomaly], BoolArray, float]:
    """Anomalies on the unrolled wall (see module docstring).

    ``point_sigma_m`` is the robust spread of single points' deviations; an
    inward component must also be significant: peak · √n / σ_point ≥
    ``noise_factor`` with n the points in its cells at or above half its
    (smoothed) peak.  ``radius_m`` is the pipe's radius (m), for the wall
    slope around the clock (NaN: no component is steep, all are dents).
    Components centred within a bend of ``bends`` widened
    by half its length on either side are neither reported nor masked: there
    the straight-pipe wall reference does not hold (the axis is traced
    through the bend's chord, a ring sensor's sections are oblique and hide
    the inner side), so its deviations are not defects.  With ``points``
    (the map points' wall coordinates and deviations) a dent's depth is the
    crest of the dome fitted to its points (module docstring).

    Returns the anomalies, the (S, C) mask of cells that belong to a reported
    or outward component (dilated by one cell; for masking the reference
    refit) and the noise estimate σ̂ (m).
    """
    g = grid.smoothed_m
    sigma = robust_sigma(g)
    seed = max(cfg.detect_depth_m, cfg.noise_factor * sigma)
    low = max(cfg.region_factor * sigma, 0.5 * cfg.detect_depth_m)
    first, last = survey_rows(grid)
    inside = np.zeros(g.shape[0], dtype=bool)
    inside[first : last + 1] = True
    hole = inside[:, None] & (grid.support < 0.3)
    occupancy = np.mean(grid.count > 0, axis=1)  # a hole is an opening only in a well-seen ring
    data_end = grid.s0_m + (last + 1) * grid.step_m
    edge = int(np.ceil(0.5 * cfg.profile_step_m / grid.step_m))
    found: list[Anomaly] = []
    flagged = np.zeros(g.shape, dtype=bool)
    cell: IntArray | None = None  # each point's grid cell, once a dent needs it

    inward = np.nan_to_num(g, nan=-np.inf) > low
    lab, n = label_wrapped(inward)
    for k in range(1, n + 1):
        rows, cols = np.nonzero(lab == k)
        c = _component(grid, rows, cols, g[rows, cols], grid.deviation_m[rows, cols])
        if c["peak"] < seed or c["cells"] < cfg.min_component_cells:
            continue
        if within_bend(0.5 * (c["start"] + c["end"]), bends):
            continue
        flagged[rows, cols] = True
        length = c["end"] - c["start"]
        if c["width"] >= 300.0 and c["end"] >= data_end - 0.3:
            # where the pipe's wall stops: a cap at the wall's end, or a far wall (a manhole's)
            # seen across a stretch with no wall, which starts beyond the survey's end
            kind, s_mid, clock = "end", min(c["start"], data_end), 0.0
        elif rows.min() <= first + edge or rows.max() >= last - edge:
            continue  # the survey's first and last half profile step: sections are extrapolated
        elif (
            length >= cfg.deposit_min_length_m
            and abs(_wrap(np.array(c["clock_mid"] - 180.0))) <= cfg.deposit_clock_tolerance_deg
        ):
            kind, s_mid, clock = "deposit", 0.5 * (c["start"] + c["end"]), c["clock_mid"]
        else:
            slope = _flank_slope(grid, rows, cols, g[rows, cols], radius_m)
            kind = "obstacle" if slope >= cfg.obstacle_min_slope else "dent"
            if kind == "dent" and c["width"] > cfg.dent_max_width_deg:
                continue  # a deformation of the whole section: the profile's ovality reports it
            s_mid, clock = c["s_peak"], c["clock"]
        depth = c["quadric"] if kind == "dent" and np.isfinite(c["quadric"]) else c["top"]
        if kind == "dent" and points is not None:
            if cell is None:
                cell = _point_cells(grid, points)
            crest = _points_peak(grid, rows, cols, g[rows, cols], points, cell)
            depth = crest if np.isfinite(crest) else depth
        if kind == "deposit":
            depth = _bed_depth(grid, rows, cols, clock)
        n_half = grid.count[rows, cols][g[rows, cols] >= 0.5 * c["peak"]].sum()
        significant = c["peak"] * np.sqrt(n_half) >= cfg.noise_factor * point_sigma_m
        if not (depth >= cfg.detect_depth_m and significant):
            continue  # the smoothed peak was noise (NaN depth included)
        found.append(
            Anomaly(
                kind,
                s_mid,
                clock,
                depth,
                length,
                c["width"],
                c["start"],
                c["end"],
                {"peak_m": c["peak"]}
                if kind in ("end", "deposit")
                else {"peak_m": c["peak"], "flank_slope": slope},
            )
        )

    outward = (np.nan_to_num(g, nan=np.inf) < -low) | hole
    lab, n = label_wrapped(outward)
    depth_out = np.where(hole | ~np.isfinite(g), 1.0, -g)
    for k in range(1, n + 1):
        rows, cols = np.nonzero(lab == k)
        v = depth_out[rows, cols]
        c = _component(grid, rows, cols, v, -grid.deviation_m[rows, cols])
        if c["cells"] < cfg.min_component_cells or within_bend(
            0.5 * (c["start"] + c["end"]), bends
        ):
            continue
        if rows.min() <= first + edge or rows.max() >= last - edge:
            flagged[rows, cols] = True  # where the survey begins or ends, not a feature
            continue
        open_wall = bool(np.any(hole[rows, cols])) and float(np.mean(occupancy[rows])) >= 0.6
        finite = np.isfinite(g[rows, cols])
        depth = -float(np.max(-g[rows, cols][finite])) if np.any(finite) else float("nan")
        length = c["end"] - c["start"]
        mid = 0.5 * (c["start"] + c["end"])
        if length <= cfg.joint_max_length_m and c["width"] >= cfg.joint_min_width_deg:
            pass  # a joint: masked here, reported by pipeslam.analysis.joints
        elif (
            c["width"] >= cfg.junction_min_width_deg
            and length >= cfg.junction_min_length_m
            and (open_wall or c["peak"] >= cfg.junction_min_depth_m)
        ):
            found.append(
                Anomaly(
                    "junction",
                    mid,
                    c["clock_mid"],
                    depth,
                    length,
                    c["width"],
                    c["start"],
                    c["end"],
                    {"open": float(open_wall)},
                )
            )
        elif c["peak"] < seed:
            continue
        flagged[rows, cols] = True
    flagged = binary_dilation(flagged, structure=np.ones((3, 3), dtype=bool))
    return sorted(found, key=lambda a: a.chainage_m), flagged, sigma
