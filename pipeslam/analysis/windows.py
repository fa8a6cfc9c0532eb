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
  the core's chainage span; anomalies and segments: those whose middle does.

Chainage is made global by chaining the windows: window w's chainage 0 is
its first pose, whose chainage on window w−1's centreline (plus w−1's own
offset) is w's offset.  The core boundaries come from the window before them,
so each pose, slice and anomaly falls in exactly one core.  The RMSE is
``sqrt(Σ e² / (n − 5m))`` over every kept straight segment, each against the
points of its own window.  A map whose poses travel less than
``window_m + 2·overlap_m`` (or without ``point_pose_index``) is analysed in one
piece, exactly as :func:`analyze` does.  Known seams: an extended anomaly
crossing a core boundary is reported by each window that sees its middle in
its own core (so once, twice if the windows disagree on its extent).
"""

from __future__ import annotations

import dataclasses
import logging
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pipeslam.analysis.centerline import Centerline, WallCoordinates, project_points
from pipeslam.analysis.deviation import SliceSections, WallGrid
from pipeslam.analysis.harmonics import HarmonicFit
from pipeslam.analysis.pipeline import PipeAnalysis, analyze
from pipeslam.analysis.profile import Profile
from pipeslam.analysis.segments import Segment, mission_diameter
from pipeslam.config import PipeslamConfig
from pipeslam.cylinder import cylinder_residuals
from pipeslam.errors import ConfigError, EstimationError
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
    products: RunProducts, k0: int, k1: int, rows: NDArray[np.int64] | slice, offset: float
) -> RunProducts:
    """The products of keyframes [k0, k1): their points (``rows``) and pieces, chainage − offset."""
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
        ],
    )


def _shifted(item: Any, offset: float) -> Any:
    """An anomaly or segment with its chainages moved by ``offset``."""
    fields = {"start_m": item.start_m + offset, "end_m": item.end_m + offset}
    if hasattr(item, "chainage_m"):
        fields["chainage_m"] = item.chainage_m + offset
    return dataclasses.replace(item, **fields)


def _residual_sums(
    segments: list[Segment], points: FloatArray, chainage: FloatArray, clean: NDArray[np.bool_]
) -> tuple[float, int, int]:
    """Σ e², points and straight segments of the cylinder residuals (window-local chainage)."""
    e2, n, m = 0.0, 0, 0
    for seg in segments:
        if seg.kind != "straight" or seg.axis_point is None or seg.axis_direction is None:
            continue
        inside = clean & (chainage >= seg.start_m) & (chainage < seg.end_m)
        e = cylinder_residuals(
            points[inside], seg.axis_point, seg.axis_direction, seg.diameter_m / 2
        )
        e2, n, m = e2 + float(np.sum(e**2)), n + int(inside.sum()), m + 1
    return e2, n, m


class _Stitch:
    """Accumulates the kept parts of each window into one :class:`PipeAnalysis`."""

    def __init__(self, n_points: int, n_windows: int):
        self.chainage = np.full(n_points, np.nan, dtype=np.float32)
        self.clock = np.full(n_points, np.nan, dtype=np.float32)
        self.rho = np.full(n_points, np.nan, dtype=np.float32)
        self.station = np.zeros(n_points, dtype=np.int32)
        self.deviation = np.full(n_points, np.nan, dtype=np.float32)
        self.weights = np.zeros(n_points, dtype=np.float32)
        self.anomalous = np.zeros(n_points, dtype=bool)
        self.slices: list[tuple[NDArray[np.bool_], float, SliceSections, Profile]] = []
        self.stations: list[tuple[NDArray[np.bool_], float, Centerline]] = []
        self.grids: list[tuple[float, float, float, WallGrid]] = []
        self.anomalies: list[Any] = []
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
        s_slice = a.sections.chainage_m + off
        self.slices.append(((s_slice >= lo) & (s_slice < hi), off, a.sections, a.profile))
        s_station = a.centerline.chainage_m + off
        in_core = (s_station >= lo) & (s_station < hi)
        if in_core.any():  # station indices into the stitched centreline
            n_before = sum(int(m.sum()) for m, _, _ in self.stations)
            first, n_mine = int(np.argmax(in_core)), int(in_core.sum())
            local = np.clip(wc.station[keep] - first, 0, n_mine - 1)
            self.station[rows] = local + n_before
        self.stations.append((in_core, off, a.centerline))
        self.grids.append((off, lo, hi, a.grid))
        self.anomalies += [_shifted(x, off) for x in a.anomalies if lo <= x.chainage_m + off < hi]
        mine = [s for s in a.segments if lo <= 0.5 * (s.start_m + s.end_m) + off < hi]
        clean = ~a.anomalous
        for i, v in enumerate(_residual_sums(mine, window.points_map, a.coords.chainage_m, clean)):
            self.residuals[i] += v
        self.segments += [_shifted(s, off) for s in mine]
        self.sigmas.append(a.noise_sigma_m)
        self.notes += [n for n in a.notes if n not in self.notes]

    def result(self) -> PipeAnalysis:
        """The stitched analysis."""
        cl_parts = [(m, off, c) for m, off, c in self.stations if m.any()]
        centerline = Centerline(
            chainage_m=np.concatenate([c.chainage_m[m] + off for m, off, c in cl_parts]),
            points_map=np.concatenate([c.points_map[m] for m, _, c in cl_parts]),
            tangent=np.concatenate([c.tangent[m] for m, _, c in cl_parts]),
            up=np.concatenate([c.up[m] for m, _, c in cl_parts]),
            radius_m=np.concatenate([c.radius_m[m] for m, _, c in cl_parts]),
        )
        sl = [(m, off, s, p) for m, off, s, p in self.slices if m.any()]
        sections = SliceSections(
            chainage_m=np.concatenate([s.chainage_m[m] + off for m, off, s, _ in sl]),
            s0_m=float(sl[0][2].chainage_m[sl[0][0]][0] + sl[0][1] - 0.5 * sl[0][2].step_m),
            step_m=sl[0][2].step_m,
            fit=HarmonicFit(
                coeffs=np.concatenate([s.fit.coeffs[m] for m, _, s, _ in sl]),
                cov=np.concatenate([s.fit.cov[m] for m, _, s, _ in sl]),
                scale=np.concatenate([s.fit.scale[m] for m, _, s, _ in sl]),
                count=np.concatenate([s.fit.count[m] for m, _, s, _ in sl]),
                weights=self.weights,
            ),
            reference=np.concatenate([s.reference[m] for m, _, s, _ in sl]),
        )
        profile = Profile(
            **{
                f.name: np.concatenate(
                    [
                        getattr(p, f.name)[m] + (off if f.name == "chainage_m" else 0)
                        for m, off, _, p in sl
                    ]
                )
                for f in dataclasses.fields(Profile)
            }
        )
        e2, n, m = self.residuals
        diameter, diameter_sigma = mission_diameter(self.segments)
        return PipeAnalysis(
            centerline=centerline,
            coords=WallCoordinates(
                self.chainage, self.clock, self.rho, self.station.astype(np.int64)
            ),
            deviation_m=self.deviation,
            anomalous=self.anomalous,
            sections=sections,
            grid=self._grid(),
            profile=profile,
            anomalies=sorted(self.anomalies, key=lambda x: x.chainage_m),
            segments=sorted(self.segments, key=lambda s: s.start_m),
            diameter_m=diameter,
            diameter_sigma_m=diameter_sigma,
            rmse_m=float(np.sqrt(e2 / (n - 5 * m))) if n > 5 * m else float("nan"),
            noise_sigma_m=float(np.median(self.sigmas)),
            notes=self.notes,
        )

    def _grid(self) -> WallGrid:
        """One regular grid from the first window's row origin; each row from the core holding it."""
        g0 = self.grids[0][3]
        step, s0 = g0.step_m, g0.s0_m + self.grids[0][0]
        last = max(off + g.s0_m + g.deviation_m.shape[0] * step for off, _, _, g in self.grids)
        n_rows, n_c = int(np.ceil((last - s0) / step)), g0.deviation_m.shape[1]
        names = ("deviation_m", "smoothed_m", "sharp_m", "support")
        out = {k: np.full((n_rows, n_c), np.nan) for k in names}
        count = np.zeros((n_rows, n_c), dtype=np.int64)
        for off, lo, hi, g in self.grids:
            centre = g.chainage_m + off
            take = np.flatnonzero((centre >= lo) & (centre < hi))
            row = np.clip(np.floor((centre[take] - s0) / step).astype(np.int64), 0, n_rows - 1)
            for k in names:
                out[k][row] = getattr(g, k)[take]
            count[row] = g.count[take]
        return WallGrid(s0_m=s0, step_m=step, clock_step_deg=g0.clock_step_deg, count=count, **out)


def analyze_mission(
    products: RunProducts, config: PipeslamConfig, *, window_m: float = 25.0, overlap_m: float = 3.0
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
    stitch = _Stitch(len(products.points_map), len(bounds) - 1)
    offset, s_lo = 0.0, -np.inf
    for w in range(len(bounds) - 1):
        k_lo, k_hi = int(bounds[w]), int(bounds[w + 1])
        k0 = int(np.searchsorted(travel, travel[k_lo] - overlap_m))
        k1 = int(np.searchsorted(travel, travel[k_hi - 1] + overlap_m, side="right"))
        rows_w = slice(starts[k0], starts[k1]) if order is None else order[starts[k0] : starts[k1]]
        window = _window_products(products, k0, k1, rows_w, offset)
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
            "analysis window %d: keyframes %d-%d, chainage %.1f-%.1f m", w, k0, k1, s_lo, s_hi
        )
        if not last:  # the next window's chainage 0 is its first pose, placed on this centreline
            offset += chainage(int(np.searchsorted(travel, travel[k_hi] - overlap_m)))
            s_lo = s_hi
    if not stitch.stations:
        raise EstimationError(
            f"no analysis window could be analysed: {'; '.join(stitch.notes[1:])}"
        )
    return stitch.result()
