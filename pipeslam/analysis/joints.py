"""Joint gaps: narrow circumferential bands where the wall steps outward.

A joint gap between two pipe pieces is often narrower than a wall-grid cell
(1 cm against 2 cm), so it is found on rings of ``joint_bin_m`` along the
axis instead: over each window of two neighbouring rings, f = the points
deeper outward than ``t = max(3 σ_point, detect_depth_m / 10)`` (σ_point the
robust spread of single points' deviations; the floor only binds on
noise-free data) over the mean count of one ring (so a gap split by a ring
edge counts fully), less its median over ±2.5 ``joint_max_length_m`` (the
wall's own outward rate on both sides).  f · ``joint_bin_m`` is the width of
the band that steps outward: a clean wall has f ≈ 0 (a 3σ tail); a gap as
wide as a ring has f ≈ the share of its points past t.  t is a noise level,
not a depth: a gap is seen shallower than it is over part of its width (a ray
at angle α to the wall reaches depth (g − x)·tan α at x from the gap's near
edge before it meets the far face), so a depth threshold cuts the band a
sensor looking along the wall sees: pirate-50's 6 mm × 4 mm sleeve gap seen by
the 30° laser cone gave f = 0.24 past 1.5 mm (missed), 0.59 past 3σ = 0.75 mm,
while the clean wall outside bends and junctions stayed at f ≤ 0.007.

Seen from close by (0.3–0.5 m along the pipe, grazing the wall at a forward
LiDAR's field edge) the clean wall itself returns many points past t, and a
standstill piles copies of one such view into one ring.  So, when each point's
viewing pose is known (``view_chainage_m``), a window is judged by its *excess*
instead: each point's outward indicator minus the wall's outward rate p(d) at its
view distance d = s − s_view (p: per 2 cm of d, the median over 1 m stretches of
the survey of the share past t, so the rate comes from the run itself), summed
over the window with the one view that adds most left out (viewing poses less
than ``joint_view_cell_m`` apart along the pipe, chained, are one view), divided
by the mean ring count of the rest, less the median of that over ±2.5
``joint_max_length_m`` (a broad rise, such as a deposit's edge, is no gap).
On a map whose views overlap, a joint must also step outward where the clean
wall does not: the excess of the points seen from *quiet* view distances
(p(d) ≤ 5 %) alone, per their mean ring count, must reach 0.01.  Near, grazing
views (p of 10–20 % at 0.2–0.45 m, and varying along the pipe) can pile up an
excess by themselves: sewer-32's false joint at 9.06 m scored 0.044 from them
while no view from 0.5 m on saw an outward point there (quiet excess −0.002;
its real joints 0.03–0.18).  Quiet views are also near ones: a ray from a
sensor near the axis meets the wall at slope R/d, so over a gap of width g it
reaches depth g·R/d at most, and a view farther than d_max = ``joint_max_length_m``
· R / t (1.8 m in a 30 cm sewer) sees no gap past t at all; its outward points
there are its pose's attitude error over the long lever (0.085° is 3.4 mm at
2.3 m), and sewer-92's false joint at 9.09 m took its quiet excess (0.024)
from views 2.2–2.5 m back that put the clean wall outward at 0–90° of clock.  A
joint is seen stepping out from several poses; one view's pile, however large,
then adds nothing.  Windows seen from fewer than ``_MIN_VIEWS`` views keep f
where that is how the map was seen (the median window has fewer views: a ring
sensor sees each ring once); on a map whose views overlap they are not judged
(the survey's ends, a stretch only a standstill saw: the demo's start showed a
false 5 mm gap there by f).
Runs of windows with f ≥ ``joint_min_fraction`` (excess ≥ ``joint_min_excess``)
that are at most ``joint_max_length_m`` long,
whose outward points fill at least ``joint_min_width_deg`` of the clock (in
30° sectors) and that lie inside the survey (half a profile step from its
ends) are joints.  Depth is the median deviation of the outward points (m,
negative = outward), chainage the middle of the run.

:func:`joint_geometry` adds how the pipe continues across each joint: lines
fitted to the slice centres (centreline point + the slice's first harmonic)
within ``window_m`` before and after it give the axis step (offset, ⟂ the
axis, m, and its clock direction: where the downstream piece sits) and the
angle between the two axes (deflection, deg, and the clock direction the
downstream axis turns to).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import label, median_filter

from pipeslam.analysis.anomalies import Anomaly
from pipeslam.analysis.centerline import Centerline
from pipeslam.analysis.deviation import SliceSections
from pipeslam.config import AnalysisConfig

__all__ = ["detect_joints", "joint_geometry"]

FloatArray = NDArray[np.floating[Any]]


def detect_joints(
    chainage_m: FloatArray,
    clock_deg: FloatArray,
    deviation_m: FloatArray,
    point_sigma_m: float,
    span_m: tuple[float, float],
    cfg: AnalysisConfig,
    view_chainage_m: FloatArray | None = None,
    wall_radius_m: float | None = None,
) -> list[Anomaly]:
    """Joint gaps along the pipe (see module docstring).

    ``chainage_m``, ``clock_deg``, ``deviation_m`` (N,) per map point (m, deg,
    m with + into the pipe); ``point_sigma_m`` the robust spread of single
    points' deviations (m); ``span_m`` the surveyed chainage range;
    ``view_chainage_m`` (N,) or None: the chainage of the pose each point was
    seen from (m); ``wall_radius_m`` the pipe's radius (m), which bounds the view distances
    that can see into a gap (None: every view distance counts).
    """
    step = cfg.joint_bin_m
    ok = np.isfinite(deviation_m)
    s, clock, dev = chainage_m[ok], clock_deg[ok], deviation_m[ok]
    s0 = float(np.floor(s.min() / step) * step)
    n = int(np.floor((s.max() - s0) / step)) + 1
    ring = np.floor((s - s0) / step).astype(np.int64)
    threshold = max(3.0 * point_sigma_m, 0.1 * cfg.detect_depth_m)
    out = dev < -threshold
    total = np.bincount(ring, minlength=n + 1).astype(float)
    n_out = np.bincount(ring, weights=out.astype(float), minlength=n + 1)
    # outward points in a window of two rings per mean ring count: a gap split by a ring edge counts fully
    frac = (n_out[:-1] + n_out[1:]) / np.maximum(0.5 * (total[:-1] + total[1:]), 1.0)
    total = total[:-1]
    # above the wall's own outward rate on both sides (the median over ±2.5 joint lengths)
    half = round(2.5 * cfg.joint_max_length_m / step)
    frac = frac - median_filter(frac, size=2 * half + 1, mode="constant")  # no wall beyond the data
    sector = np.floor(clock / 30.0).astype(np.int64) % 12
    per_sector = np.bincount(ring[out] * 12 + sector[out], minlength=(n + 1) * 12).reshape(
        n + 1, 12
    )
    per_sector = per_sector[:-1] + per_sector[1:]
    centre = s0 + (np.arange(n) + 1.0) * step  # window k spans rings k and k + 1
    margin = 0.5 * cfg.profile_step_m
    inside = (centre > span_m[0] + margin) & (centre < span_m[1] - margin) & (total >= 20)
    joint = frac >= cfg.joint_min_fraction
    details = {"outward_fraction": frac}
    if view_chainage_m is not None:
        # the farthest view that can see a gap of joint_max_length_m past the threshold
        max_view = (
            np.inf if wall_radius_m is None else cfg.joint_max_length_m * wall_radius_m / threshold
        )
        excess, n_views, quiet = _view_excess(
            ring, n, out, s, view_chainage_m[ok], cfg.joint_view_cell_m, max_view
        )
        # above the local background (the median over ±2.5 joint lengths): a broad rise is no joint
        excess = excess - median_filter(excess, size=2 * half + 1, mode="nearest")
        multi = n_views >= _MIN_VIEWS
        overlapping = bool(inside.any()) and float(np.median(n_views[inside])) >= _MIN_VIEWS
        if overlapping:
            # a map whose views overlap (a forward LiDAR): a window seen from fewer views lies
            # where the survey thins (its ends, one standstill's view), and its point share is
            # the very pile the excess discounts, so it is not judged at all
            # and a gap steps outward also where the clean wall does not: an excess built only
            # from near, grazing views (their own rate 10-20 % and varying) is no gap
            joint = multi & (excess >= cfg.joint_min_excess) & (quiet >= _MIN_QUIET_EXCESS)
        else:  # each ring seen about once (a ring sensor): the point share is all there is
            joint = np.where(multi, excess >= cfg.joint_min_excess, joint)
        details["outward_excess"] = np.where(multi, excess, np.nan)
        details["quiet_excess"] = quiet
    runs, n_runs = label(inside & joint)
    joints: list[Anomaly] = []
    for k in range(1, n_runs + 1):
        idx = np.flatnonzero(runs == k)
        length = max(len(idx) - 1, 1) * step
        width = 30.0 * np.count_nonzero(per_sector[idx].sum(axis=0) >= 2)
        if length > cfg.joint_max_length_m or width < cfg.joint_min_width_deg:
            continue
        in_run = out & np.isin(ring, np.concatenate([idx, idx + 1]))
        start, end = (
            s0 + (idx[0] + 1) * step - 0.5 * length,
            s0 + (idx[-1] + 1) * step + 0.5 * length,
        )
        start, end = 0.5 * (start + end) - 0.5 * length, 0.5 * (start + end) + 0.5 * length
        joints.append(
            Anomaly(
                "joint_gap",
                0.5 * (start + end),
                0.0,
                float(np.median(dev[in_run])),
                length,
                width,
                start,
                end,
                {
                    key: float(v[idx][np.isfinite(v[idx])].max())
                    for key, v in details.items()
                    if np.isfinite(v[idx]).any()
                },
            )
        )
    return joints


_VIEW_BIN_M = 0.02  # bins of view distance for the wall's outward rate p(d)
_RATE_STRETCH_M = 1.0  # stretches of the survey over which p(d) is taken, then the median
_MIN_RATE_POINTS = 50  # points a (stretch, view bin) needs to give a share
_MIN_VIEW_POINTS = 10  # points a view needs in a window to count as one
_MIN_VIEWS = 3  # views a window needs to be judged by its excess
_QUIET_RATE = (
    0.05  # view distances where the clean wall steps outward at most this often are "quiet"
)
_MIN_QUIET_EXCESS = 0.01  # excess a joint must also show from its quiet view distances alone


def _view_excess(
    ring: NDArray[np.int64],
    n: int,
    out: NDArray[np.bool_],
    s: FloatArray,
    s_view: FloatArray,
    cell_m: float,
    max_view_m: float,
) -> tuple[FloatArray, NDArray[np.int64], FloatArray]:
    """Per window k (rings k, k + 1): the outward excess over p(view distance) with the
    view adding most left out, per mean ring count of the rest; the views seeing it; and
    the excess of the points seen from quiet distances (p(d) ≤ ``_QUIET_RATE``, |d| ≤
    ``max_view_m``) alone, per their mean ring count (NaN where no such point)."""
    d = s - s_view
    d_bin = np.floor(d / _VIEW_BIN_M).astype(np.int64)
    d_bin -= d_bin.min()
    n_d = int(d_bin.max()) + 1
    stretch = np.floor((s - s.min()) / _RATE_STRETCH_M).astype(np.int64)
    key = stretch * n_d + d_bin
    size = (int(stretch.max()) + 1) * n_d
    count = np.bincount(key, minlength=size).reshape(-1, n_d).astype(float)
    n_out = np.bincount(key, weights=out.astype(float), minlength=size).reshape(-1, n_d)
    share = np.where(count >= _MIN_RATE_POINTS, n_out / np.maximum(count, 1.0), np.nan)
    seen = np.isfinite(share).any(axis=0)
    rate = np.full(n_d, float(n_out.sum() / count.sum()))  # bins no stretch fills: the mean rate
    rate[seen] = np.nanmedian(share[:, seen], axis=0)
    excess = out - rate[d_bin]
    quiet = (rate[d_bin] <= _QUIET_RATE) & (np.abs(d) <= max_view_m)
    q_window = np.concatenate([ring[quiet], ring[quiet] - 1])
    q_keep = (q_window >= 0) & (q_window < n)
    q_sum = np.bincount(q_window[q_keep], weights=np.tile(excess[quiet], 2)[q_keep], minlength=n)
    q_count = np.bincount(q_window[q_keep], minlength=n).astype(float)
    quiet_excess = np.where(q_count > 0, q_sum / np.maximum(0.5 * q_count, 1.0), np.nan)
    # views: viewing chainages chained while consecutive ones are < cell_m apart (a standstill is one)
    stops = np.unique(s_view)
    chain = np.concatenate([[0], np.cumsum(np.diff(stops) >= cell_m)])
    view = chain[np.searchsorted(stops, s_view)]
    n_v = int(chain[-1]) + 1
    window = np.concatenate([ring, ring - 1])  # each point is in windows ring and ring − 1
    keep = (window >= 0) & (window < n)
    cell, inv = np.unique(
        window[keep] * n_v + np.concatenate([view, view])[keep], return_inverse=True
    )
    c_count = np.bincount(inv).astype(float)
    c_excess = np.bincount(inv, weights=np.concatenate([excess, excess])[keep])
    c_window = cell // n_v
    total = np.bincount(c_window, weights=c_count, minlength=n)
    summed = np.bincount(c_window, weights=c_excess, minlength=n)
    n_views = np.bincount(c_window[c_count >= _MIN_VIEW_POINTS], minlength=n)
    order = np.lexsort((-c_excess, c_window))  # per window, the view adding most excess first
    first = order[np.searchsorted(c_window[order], np.arange(n)).clip(0, len(order) - 1)]
    top = c_window[first] == np.arange(n)
    summed -= np.where(top, c_excess[first], 0.0)
    total -= np.where(top, c_count[first], 0.0)
    return summed / np.maximum(0.5 * total, 1.0), n_views, quiet_excess


def _clock_of(v: FloatArray, up: FloatArray, right: FloatArray) -> float:
    return float(np.degrees(np.arctan2(v @ right, v @ up)) % 360.0)


def joint_geometry(
    joints: list[Anomaly],
    sections: SliceSections,
    cl: Centerline,
    window_m: float = 0.6,
    gap_m: float = 0.06,
) -> list[Anomaly]:
    """The joints with ``offset_m``, ``offset_clock_deg``, ``deflection_deg``, ``deflection_clock_deg``
    in their details (see module docstring); a joint without 3 slices on each side is returned as is."""
    c = sections.fit.coeffs
    good = np.isfinite(c[:, 0])
    s = sections.chainage_m[good]
    k = np.clip(np.searchsorted(cl.chainage_m, s), 0, len(cl.chainage_m) - 1)
    centres = cl.point_at(s) + c[good, 1:2] * cl.up[k] + c[good, 2:3] * cl.right[k]
    out: list[Anomaly] = []
    for j in joints:
        sides = []
        for lo, hi in (
            (j.chainage_m - window_m, j.chainage_m - gap_m),
            (j.chainage_m + gap_m, j.chainage_m + window_m),
        ):
            sel = (s >= lo) & (s <= hi)
            if np.count_nonzero(sel) < 3:
                break
            A = np.stack([np.ones(np.count_nonzero(sel)), s[sel] - j.chainage_m], axis=1)
            coef, *_ = np.linalg.lstsq(
                A, centres[sel], rcond=None
            )  # rows: point at the joint, direction
            sides.append(coef)
        if len(sides) < 2:
            out.append(j)
            continue
        m = int(np.clip(np.searchsorted(cl.chainage_m, j.chainage_m), 0, len(cl.chainage_m) - 1))
        t, up, right = cl.tangent[m], cl.up[m], cl.right[m]
        step = sides[1][0] - sides[0][0]
        step -= (step @ t) * t
        d0, d1 = (sd[1] / np.linalg.norm(sd[1]) for sd in sides)
        turn = d1 - d0
        turn -= (turn @ t) * t
        details = {
            **j.details,
            "offset_m": float(np.linalg.norm(step)),
            "offset_clock_deg": _clock_of(step, up, right),
            "deflection_deg": float(np.degrees(np.arccos(np.clip(d0 @ d1, -1.0, 1.0)))),
            "deflection_clock_deg": _clock_of(turn, up, right),
        }
        out.append(
            Anomaly(
                j.kind,
                j.chainage_m,
                j.clock_deg,
                j.depth_m,
                j.length_m,
                j.width_deg,
                j.start_m,
                j.end_m,
                details,
            )
        )
    return out
