"""A long mission's analysis in overlapping windows along the pipe, in bounded memory.

Everything :func:`~pipeslam.analysis.pipeline.analyze` computes is local along
the pipe (slices of centimetres, running medians over a metre, pieces of a few
metres), so a long map is cut by the distance travelled between its poses
into *cores* of ``window_m``; each core is analysed together with the
keyframes within ``overlap_m`` before and after it (the window), and only the
core's results are kept:

- per point (keyframe k's points belong to the core holding k): chainage,
  clock, ρ, deviation, anomalous flag (stored as float32: 1e-7 relative);
- per slice, grid row and centreline station: those whose chainage lies in
  the core's chainage span; segments: those whose middle does; anomalies:
  those whose extent [start, end] meets the core's span.

Chainage is made global by chaining the windows: window w's chainage 0 is
its first pose, whose chainage on window w−1's centreline (plus w−1's own
offset) is w's offset.  The core boundaries come from the window before them,
so each pose, slice and anomaly falls in exactly one core.  The RMSE is
``sqrt(Σ e² / (n − 5m))`` over every kept straight segment, each against the
points of its own window.  A map whose poses travel less than
``window_m + 2·overlap_m`` (or without ``point_pose_index``) is analysed in one
piece, exactly as :func:`analyze` does.

An extended anomaly crossing a core boundary is seen by both windows, each
in its own core: two findings of one kind from neighbouring windows whose
extents meet (within a grid cell) and whose clock spans meet (within a grid
column) are one anomaly, merged (:func:`_merge_seams`): the finding whose
extent lies more inside its own core (the window that saw more around it)
is kept, its extent widened to the other's only at an end where it reaches
its own window's edge (cut off there); chainage is then the extent's
middle and length the extent, as the contract defines them.
Each window gets only the estimator's pieces that reach into it, so a
window's work does not grow with the mission's length.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pipeslam.analysis.anomalies import Anomaly
from pipeslam.analysis.centerline import Centerline, WallCoordinates, project_points
from pipeslam.analysis.deviation import SliceSections, WallGrid
from pipeslam.analysis.harmonics import HarmonicFit
from pipeslam.analysis.pipeline import PipeAnalysis, analyze
from pipeslam.analysis.profile import Profile
from pipeslam.analysis.segments import Segment, mission_diameter, residual_sums
from pipeslam.config import PipeslamConfig
from pipeslam.errors import ConfigError, EstimationError
from pipeslam.memory import release_free_memory
from pipeslam.products import RunProducts
from pipeslam.types import Trajectory

__all__ = ["analyze_mission"]

log = logging.getLogger(__name__)

FloatArray = NDArray[np.floating[Any]]


@dataclasses.dataclass(slots=True)
class _Core:
    """One window's kept part: keyframes [k_lo, k_hi), chainage [s_lo, s_hi), its offset."""

    k_lo: int
    k_hi: int
    s_lo: float
    s_hi: float
    offset: float


def _travel(positions: FloatArray) -> FloatArray:
    """Cumulative path length (K,) through the positions (K, 3), 0 at the first."""
    step = np.linalg.norm(np.diff(positions, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(step)])


def _window_products(
    products: RunProducts,
    k0: int,
    k1: int,
    rows: NDArray[np.int64] | slice,
    offset: float,
    span_m: tuple[float, float],
) -> RunProducts:
    """The products of keyframes [k0, k1): their points (``rows``), chainage − offset.

    Of the estimator's pieces only those meeting the global chainage span
    ``span_m`` are handed on (shifted by −offset).
    """
    traj = products.trajectory
    cov = None if traj.covariance is None else traj.covariance[k0:k1]
    pidx = np.asarray(products.point_pose_index)
    sigma = products.point_sigma_m
    return RunProducts(
        method=products.method,
        mode=products.mode,
        sensor=products.sensor,
        trajectory=Trajectory(traj.t_ns[k0:k1], traj.T_map_base[k0:k1], cov),
        points_map=products.points_map[rows],
        point_sigma_m=None if sigma is None else sigma[rows],
        point_pose_index=pidx[rows] - k0,
        pieces=[
            dataclasses.replace(p, start_m=p.start_m - offset, end_m=p.end_m - offset)
            for p in products.pieces
            if p.end_m >= span_m[0] and p.start_m <= span_m[1]
        ],
    )


def _shifted(item: Any, offset: float) -> Any:
    """An anomaly or segment with its chainages moved by ``offset``."""
    fields = {"start_m": item.start_m + offset, "end_m": item.end_m + offset}
    if hasattr(item, "chainage_m"):
        fields["chainage_m"] = item.chainage_m + offset
    return dataclasses.replace(item, **fields)


_WHOLE_SECTION = ("bend", "joint_gap", "end")  # findings of the whole section: clock not compared

_GRID_FIELDS = ("deviation_m", "smoothed_m", "sharp_m", "support", "count")


class _Stitch:
    """Accumulates the kept (core) parts of each window into one :class:`PipeAnalysis`.

    Only the cores' slices, stations and grid rows are copied out of each
    window's analysis, so what is kept grows with the cores, not the windows.
    """

    def __init__(self, n_points: int, n_windows: int, shared_sigma_m: float = 0.0):
        self.shared_sigma_m = shared_sigma_m  # mission-wide diameter sigma (segments.mission_diameter)
        self.chainage = np.full(n_points, np.nan, dtype=np.float32)
        self.clock = np.full(n_points, np.nan, dtype=np.float32)
        self.rho = np.full(n_points, np.nan, dtype=np.float32)
        self.station = np.zeros(n_points, dtype=np.int64)  # int64 as WallCoordinates: no copy
        self.deviation = np.full(n_points, np.nan, dtype=np.float32)
        self.weights = np.zeros(n_points, dtype=np.float32)
        self.anomalous = np.zeros(n_points, dtype=bool)
        self.slices: list[dict[str, NDArray[Any]]] = []
        self.stations: list[dict[str, NDArray[Any]]] = []
        self.grids: list[dict[str, Any]] = []
        self.step_m = self.step_grid = self.clock_step_deg = float("nan")
        self.anomalies: list[_Finding] = []
        self.segments: list[Segment] = []
        self.residuals = [0.0, 0, 0]
        self.sigmas: list[float] = []
        self.notes: list[str] = [f"analysed in {n_windows} overlapping windows along the pipe"]

    def add(
        self,
        a: PipeAnalysis,
        core: _Core,
        rows: NDArray[np.int64] | slice,
        keep: slice,
        window: RunProducts,
    ) -> None:
        """Keep window analysis ``a``'s core (``keep``: its points' positions in the window)."""
        off, lo, hi = core.offset, core.s_lo, core.s_hi
        wc = a.coords
        self.chainage[rows] = wc.chainage_m[keep] + off
        self.clock[rows] = wc.clock_deg[keep]
        self.rho[rows] = wc.rho_m[keep]
        self.deviation[rows] = a.deviation_m[keep]
        self.weights[rows] = a.sections.fit.weights[keep]
        self.anomalous[rows] = a.anomalous[keep]
        sec, fit, prof = a.sections, a.sections.fit, a.profile
        m = (sec.chainage_m + off >= lo) & (sec.chainage_m + off < hi)
        self.step_m = sec.step_m
        self.slices.append(
            {
                "chainage_m": sec.chainage_m[m] + off,
                "coeffs": fit.coeffs[m],
                "cov": fit.cov[m],
                "scale": fit.scale[m],
                "count": fit.count[m],
                "reference": sec.reference[m],
                **{
                    f"profile.{f.name}": getattr(prof, f.name)[m]
                    for f in dataclasses.fields(Profile)
                    if f.name != "chainage_m"
                },
            }
        )
        cl = a.centerline
        in_core = (cl.chainage_m + off >= lo) & (cl.chainage_m + off < hi)
        if in_core.any():  # station indices into the stitched centreline
            n_before = sum(len(c["chainage_m"]) for c in self.stations)
            first, n_mine = int(np.argmax(in_core)), int(in_core.sum())
            local = np.clip(wc.station[keep] - first, 0, n_mine - 1)
            self.station[rows] = local + n_before
        self.stations.append(
            {
                "chainage_m": cl.chainage_m[in_core] + off,
                "points_map": cl.points_map[in_core],
                "tangent": cl.tangent[in_core],
                "up": cl.up[in_core],
                "radius_m": cl.radius_m[in_core],
            }
        )
        g = a.grid
        take = (g.chainage_m + off >= lo) & (g.chainage_m + off < hi)
        self.step_grid, self.clock_step_deg = g.step_m, g.clock_step_deg
        self.grids.append(
            {
                "s0_m": g.s0_m + off,
                "centre_m": g.chainage_m[take] + off,
                **{k: getattr(g, k)[take] for k in _GRID_FIELDS},
            }
        )
        seen = (float(np.nanmin(wc.chainage_m)) + off, float(np.nanmax(wc.chainage_m)) + off)
        for x in a.anomalies:
            s0, s1 = x.start_m + off, x.end_m + off
            if s1 >= lo and s0 < hi:
                inside = max(min(s1, hi) - max(s0, lo), 0.0) / (s1 - s0) if s1 > s0 else 1.0
                self.anomalies.append(_Finding(_shifted(x, off), len(self.grids), inside, seen))
        mine = [s for s in a.segments if lo <= 0.5 * (s.start_m + s.end_m) + off < hi]
        clean = ~a.anomalous
        for i, v in enumerate(residual_sums(mine, window.points_map, a.coords.chainage_m, clean)):
            self.residuals[i] += v
        self.segments += [_shifted(s, off) for s in mine]
        self.sigmas.append(a.noise_sigma_m)
        self.notes += [n for n in a.notes if n not in self.notes]

    def result(self) -> PipeAnalysis:
        """The stitched analysis."""

        def cat(parts: list[dict[str, Any]], key: str) -> NDArray[Any]:
            return np.concatenate([p[key] for p in parts])

        centerline = Centerline(
            **{
                k: cat(self.stations, k)
                for k in ("chainage_m", "points_map", "tangent", "up", "radius_m")
            }
        )
        s_mid = cat(self.slices, "chainage_m")
        sections = SliceSections(
            chainage_m=s_mid,
            s0_m=float(s_mid[0] - 0.5 * self.step_m),
            step_m=self.step_m,
            fit=HarmonicFit(
                coeffs=cat(self.slices, "coeffs"),
                cov=cat(self.slices, "cov"),
                scale=cat(self.slices, "scale"),
                count=cat(self.slices, "count"),
                weights=self.weights,
            ),
            reference=cat(self.slices, "reference"),
        )
        profile = Profile(
            chainage_m=s_mid,
            **{
                f.name: cat(self.slices, f"profile.{f.name}")
                for f in dataclasses.fields(Profile)
                if f.name != "chainage_m"
            },
        )
        e2, n, m = self.residuals
        diameter, diameter_sigma = mission_diameter(self.segments, self.shared_sigma_m)
        return PipeAnalysis(
            centerline=centerline,
            coords=WallCoordinates(self.chainage, self.clock, self.rho, self.station),
            deviation_m=self.deviation,
            anomalous=self.anomalous,
            sections=sections,
            grid=self._grid(),
            profile=profile,
            anomalies=_merge_seams(self.anomalies, self.step_grid, self.clock_step_deg),
            segments=sorted(self.segments, key=lambda s: s.start_m),
            diameter_m=diameter,
            diameter_sigma_m=diameter_sigma,
            rmse_m=float(np.sqrt(e2 / (n - 5 * m))) if n > 5 * m else float("nan"),
            noise_sigma_m=float(np.median(self.sigmas)),
            notes=self.notes,
        )

    def _grid(self) -> WallGrid:
        """One regular grid from the first window's row origin; each row from the core holding it."""
        step, s0 = self.step_grid, self.grids[0]["s0_m"]
        last = max(float(g["centre_m"].max(initial=s0)) for g in self.grids) + step
        n_rows = max(int(np.ceil((last - s0) / step)), 1)
        n_c = self.grids[0]["deviation_m"].shape[1]
        rows = [
            np.clip(np.floor((g["centre_m"] - s0) / step).astype(np.int64), 0, n_rows - 1)
            for g in self.grids
        ]
        out: dict[str, NDArray[Any]] = {}
        for k in _GRID_FIELDS:  # each field's kept rows are dropped once copied: one field extra
            out[k] = (
                np.zeros((n_rows, n_c), dtype=np.int64)
                if k == "count"
                else np.full((n_rows, n_c), np.nan)
            )
            for g, row in zip(self.grids, rows, strict=True):
                out[k][row] = g.pop(k)
        return WallGrid(s0_m=s0, step_m=step, clock_step_deg=self.clock_step_deg, **out)


@dataclasses.dataclass(slots=True)
class _Finding:
    """A window's anomaly (global chainage), the window's index, its extent's share inside
    that window's core, and the chainage span (m) the window's points cover."""

    anomaly: Anomaly
    window: int
    share: float
    seen_m: tuple[float, float]


def _merge_seams(found: list[_Finding], tol_m: float, tol_deg: float) -> list[Anomaly]:
    """The windows' findings, sorted by chainage, with each seam's pair merged (module docstring).

    Two findings merge when they are of one kind, come from neighbouring
    windows, their extents meet within ``tol_m`` and their clock spans
    (middle ± width / 2, around the clock) within ``tol_deg`` (not compared
    for bends, joint gaps and ends, which are the whole section's).
    """
    out: list[_Finding] = []
    for f in sorted(found, key=lambda f: f.anomaly.start_m):
        x = f.anomaly
        mate = next(
            (
                i
                for i in range(len(out) - 1, -1, -1)
                if out[i].anomaly.kind == x.kind
                and abs(out[i].window - f.window) == 1
                and out[i].anomaly.end_m + tol_m >= x.start_m
                and (x.kind in _WHOLE_SECTION or _clock_gap(out[i].anomaly, x) <= tol_deg)
            ),
            None,
        )
        if mate is None:
            out.append(f)
            continue
        best, other = (f, out[mate]) if f.share > out[mate].share else (out[mate], f)
        b, o = best.anomaly, other.anomaly
        lo = min(b.start_m, o.start_m) if b.start_m <= best.seen_m[0] + tol_m else b.start_m
        hi = max(b.end_m, o.end_m) if b.end_m >= best.seen_m[1] - tol_m else b.end_m
        if (lo, hi) != (b.start_m, b.end_m):  # cut off by its window: the other saw more
            b = dataclasses.replace(
                b, start_m=lo, end_m=hi, chainage_m=0.5 * (lo + hi), length_m=hi - lo
            )
        out[mate] = _Finding(b, max(f.window, out[mate].window), best.share, best.seen_m)
    return sorted((f.anomaly for f in out), key=lambda a: a.chainage_m)


def _clock_gap(a: Anomaly, b: Anomaly) -> float:
    """Degrees between two findings' clock spans (middle ± width / 2), 0 where they overlap."""
    d = abs((a.clock_deg - b.clock_deg + 180.0) % 360.0 - 180.0)
    return max(d - 0.5 * (a.width_deg + b.width_deg), 0.0)


def analyze_mission(
    products: RunProducts, config: PipeslamConfig, *, window_m: float = 15.0, overlap_m: float = 3.0
) -> PipeAnalysis:
    """:func:`analyze`, in windows of ``window_m`` (+ ``overlap_m`` each side) for a long map.

    See the module docstring.  Raises :class:`ConfigError` for a window not
    longer than its overlap, :class:`EstimationError` if no window can be
    analysed (a window that cannot is left out with a note; its points keep NaN
    coordinates and deviations), and whatever :func:`analyze` raises on a short map.
    """
    if not (window_m > 0 and 0 < overlap_m < window_m):
        raise ConfigError(
            f"analysis windows: need 0 < overlap_m < window_m, got {overlap_m}, {window_m}"
        )
    pidx = products.point_pose_index
    positions = products.trajectory.positions
    travel = _travel(positions) if len(positions) else np.zeros(1)
    if pidx is None or travel[-1] <= window_m + 2 * overlap_m:
        return analyze(products, config)
    n_kf = len(positions)
    order = None if np.all(np.diff(pidx) >= 0) else np.argsort(pidx, kind="stable")
    starts = np.concatenate([[0], np.cumsum(np.bincount(pidx, minlength=n_kf))])
    n_windows = int(np.ceil(travel[-1] / window_m))
    bounds = np.searchsorted(travel, np.arange(n_windows) * window_m)
    bounds = np.unique(np.append(bounds, n_kf))
    stitch = _Stitch(len(products.points_map), len(bounds) - 1, 2.0 * config.estimator.radius_sigma_systematic_m)
    offset, s_lo = 0.0, -np.inf
    for w in range(len(bounds) - 1):
        k_lo, k_hi = int(bounds[w]), int(bounds[w + 1])
        k0 = int(np.searchsorted(travel, travel[k_lo] - overlap_m))
        k1 = int(np.searchsorted(travel, travel[k_hi - 1] + overlap_m, side="right"))
        rows_w = slice(starts[k0], starts[k1]) if order is None else order[starts[k0] : starts[k1]]
        span = (offset - overlap_m, offset + travel[k1 - 1] - travel[k0] + overlap_m)
        window = _window_products(products, k0, k1, rows_w, offset, span)
        wall, cpu = time.perf_counter(), time.process_time()
        try:
            a: PipeAnalysis | None = analyze(window, config)
        except EstimationError as err:  # e.g. a stretch without wall: the rest is still analysed
            a = None
            stitch.notes.append(f"keyframes {k_lo}-{k_hi} not analysed: {err}")

        def chainage(k: int, a: PipeAnalysis | None = a, k0: int = k0) -> float:
            """Window-local chainage of pose k: on the window's centreline, else the path length."""
            if a is None:
                return float(travel[k] - travel[k0])
            return float(project_points(a.centerline, positions[[k]]).chainage_m[0])

        last = w == len(bounds) - 2
        s_hi = np.inf if last else offset + chainage(k_hi)
        if a is not None:
            rows_c = (
                slice(starts[k_lo], starts[k_hi])
                if order is None
                else order[starts[k_lo] : starts[k_hi]]
            )
            keep = slice(starts[k_lo] - starts[k0], starts[k_hi] - starts[k0])
            stitch.add(a, _Core(k_lo, k_hi, s_lo, s_hi, offset), rows_c, keep, window)
        log.debug(
            "analysis window %d: keyframes %d-%d, %d points, chainage %.1f-%.1f m, "
            "%.2f s wall, %.2f s CPU",
            w,
            k0,
            k1,
            len(window.points_map),
            s_lo,
            s_hi,
            time.perf_counter() - wall,
            time.process_time() - cpu,
        )
        if not last:  # the next window's chainage 0 is its first pose, placed on this centreline
            offset += chainage(int(np.searchsorted(travel, travel[k_hi] - overlap_m)))
            s_lo = s_hi
        # the next window must not find this one's analysis still held, nor its freed heap
        # kept resident (glibc keeps freed blocks < 32 MB: ~100 MB a window at 1.8e4 points/m)
        del a, window, chainage
        release_free_memory()
    if not stitch.stations:
        raise EstimationError(
            f"no analysis window could be analysed: {'; '.join(stitch.notes[1:])}"
        )
    return stitch.result()
