"""Pipe segments (straight, bend, junction), the mission diameter and the cylinder RMSE.

A segment is one pipe as the analysis finds it: straight runs are cut where
the pipe changes, at the joint gaps found and where the profile's ovality or
diameter steps (:func:`pipeslam.analysis.changes.change_points`; a piece of
pipe laid oval between round ones shows as a step at each of its ends even
where a joint is not seen).  A joint cuts unless it lies within two profile
slices of another cut; a step, found on stretches of at least
``_STEP_SLICES`` slices on either side so that one near a stretch's end is
placed where it is, not where the stretch allows, cuts unless it leaves a
part shorter than ``_MIN_PART_M``.  Each
segment's ovality is the median of the profile's over it.

Where the estimator delivered pieces, each straight piece is cut so, and its
parts keep the piece's radius ± σ and axis (``piece_index`` in their
details: one estimate, however many parts).  Otherwise the chainage span is
cut at the bends and junctions found, straight runs are cut as above and
into parts of at most ``segment_max_length_m`` (a long run's axis is not one
straight line), and every straight part is fitted with a robust cylinder
(:func:`pipeslam.cylinder.fit_cylinder`, started from the centreline) on its
non-anomalous points; bends and junctions get the median of their profile
diameters (σ = 1.2533 · 1.4826 · MAD / √n).

The mission diameter is the length-weighted mean of the straight segments,
σ = sqrt(Σ (wᵢ σᵢ)²) with wᵢ = Lᵢ / ΣL over independent estimates (the parts
of one estimator piece are one, of their summed length).  The RMSE is
``sqrt(Σ eᵢ² / (n − 5m))`` of the non-anomalous points of m straight
segments against their cylinders, as in the LiDAR reconstruction paper.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pipeslam.analysis.anomalies import Anomaly, robust_sigma
from pipeslam.analysis.centerline import Centerline
from pipeslam.analysis.changes import change_points
from pipeslam.analysis.profile import Profile
from pipeslam.cylinder import cylinder_residuals, fit_cylinder
from pipeslam.errors import EstimationError
from pipeslam.products import PieceEstimate

__all__ = ["Segment", "build_segments", "mission_diameter", "residual_sums"]

FloatArray = NDArray[np.floating[Any]]
_MAX_FIT_POINTS = 20000
_MIN_PART_M = 0.5  # shortest segment a profile step may leave (m): five 10 cm profile slices
_STEP_SLICES = 3  # fewest profile slices either side of a step (the blip filter spans five)
_STEP_THRESHOLD = 6.0  # a profile step must stand this many standard errors out
_MIN_OVALITY_STEP = 0.005  # and be at least 0.5 percentage points of ovality
_MIN_DIAMETER_STEP = 0.01  # or 1 % of the diameter


@dataclass(slots=True)
class Segment:
    """One piece of pipe between chainages, with its diameter ± 1σ (m) and median ovality."""

    start_m: float
    end_m: float
    kind: str
    diameter_m: float
    sigma_m: float
    ovality: float
    source: str
    axis_point: FloatArray | None = None
    axis_direction: FloatArray | None = None
    details: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, object]:
        """The report.json record (contract keys first)."""
        return {
            "start_m": self.start_m,
            "end_m": self.end_m,
            "kind": self.kind,
            "diameter_m": self.diameter_m,
            "sigma_m": self.sigma_m,
            "ovality": self.ovality,
            "source": self.source,
            **self.details,
        }


def _profile_stats(profile: Profile, start: float, end: float) -> tuple[float, float, float]:
    sel = (
        (profile.chainage_m >= start) & (profile.chainage_m < end) & np.isfinite(profile.diameter_m)
    )
    if not np.any(sel):
        return float("nan"), float("nan"), float("nan")
    d = profile.diameter_m[sel]
    sigma = 1.2533 * robust_sigma(d) / np.sqrt(len(d))
    return float(np.median(d)), float(sigma), float(np.median(profile.ovality[sel]))


def _cuts(features: list[Anomaly], lo: float, hi: float) -> list[tuple[float, float, str]]:
    """Spans [lo, hi] cut into straight runs around the bend / junction spans."""
    spans = sorted(
        (max(a.start_m, lo), min(a.end_m, hi), a.kind)
        for a in features
        if a.end_m > lo and a.start_m < hi
    )
    out: list[tuple[float, float, str]] = []
    cursor = lo
    for a, b, kind in spans:
        if a > cursor:
            out.append((cursor, a, "straight"))
        out.append((max(a, cursor), b, kind))
        cursor = max(cursor, b)
    if hi > cursor:
        out.append((cursor, hi, "straight"))
    return [c for c in out if c[1] > c[0]]


def _breaks(profile: Profile, lo: float, hi: float, joints: list[float]) -> list[float]:
    """Where the straight run [lo, hi] changes pipe: the joints in it, then the profile's
    ovality and diameter steps between them (module docstring)."""
    step = float(np.median(np.diff(profile.chainage_m))) if len(profile.chainage_m) > 1 else 0.1
    edges = [lo, hi]
    for j in sorted(joints):
        if lo < j < hi and min(abs(j - e) for e in edges) >= 2 * step:
            edges.append(j)
    edges.sort()
    finite = np.isfinite(profile.diameter_m)
    d_ref = float(np.median(profile.diameter_m[finite])) if finite.any() else 1.0
    steps: list[float] = []
    for a, b in itertools.pairwise(edges):
        sel = (profile.chainage_m >= a) & (profile.chainage_m < b)
        s = profile.chainage_m[sel]
        for values, min_step in (
            (profile.ovality[sel], _MIN_OVALITY_STEP),
            (profile.diameter_m[sel] / d_ref, _MIN_DIAMETER_STEP),
        ):
            steps += change_points(
                s, values, min_slices=_STEP_SLICES, threshold=_STEP_THRESHOLD, min_step=min_step
            )
    for c in sorted(steps):
        if min(abs(c - e) for e in edges) >= _MIN_PART_M:
            edges.append(c)
    return sorted(edges)[1:-1]


def _split(
    spans: list[tuple[float, float, str]],
    profile: Profile,
    joints: list[float],
    max_length_m: float,
) -> list[tuple[float, float, str]]:
    """Straight spans cut where the pipe changes (:func:`_breaks`) and into equal parts of at most ``max_length_m``."""
    out: list[tuple[float, float, str]] = []
    for a, b, kind in spans:
        if kind != "straight":
            out.append((a, b, kind))
            continue
        edges = [a, *_breaks(profile, a, b, joints), b]
        for lo, hi in itertools.pairwise(edges):
            parts = max(int(np.ceil((hi - lo) / max_length_m)), 1)
            cuts = np.linspace(lo, hi, parts + 1)
            out += [(float(u), float(v), "straight") for u, v in itertools.pairwise(cuts)]
    return out


def build_segments(
    pieces: list[PieceEstimate],
    features: list[Anomaly],
    profile: Profile,
    centerline: Centerline,
    points_map: FloatArray,
    chainage_m: FloatArray,
    clean: NDArray[np.bool_],
    max_length_m: float,
    seed: int = 0,
) -> tuple[list[Segment], float, list[str]]:
    """Segments, the RMSE of the clean points of straight segments (m) and notes (see module docstring)."""
    notes: list[str] = []
    segs: list[Segment] = []
    joints = [f.chainage_m for f in features if f.kind == "joint_gap"]
    if pieces:
        for p in pieces:
            cuts = _breaks(profile, p.start_m, p.end_m, joints) if p.kind == "straight" else []
            for a, b in itertools.pairwise([p.start_m, *cuts, p.end_m]):
                _, _, ov = _profile_stats(profile, a, b)
                segs.append(
                    Segment(
                        a,
                        b,
                        p.kind,
                        2 * p.radius_m,
                        2 * p.radius_sigma_m,
                        ov,
                        "estimator",
                        p.T_map_axis[:3, 3].copy(),
                        p.T_map_axis[:3, 0].copy(),
                        {"piece_index": float(p.index)},
                    )
                )
    else:
        lo, hi = float(np.min(chainage_m)), float(np.max(chainage_m))
        rng = np.random.default_rng(seed)
        spans = _cuts([f for f in features if f.kind in ("bend", "junction")], lo, hi)
        for a, b, kind in _split(spans, profile, joints, max_length_m):
            d, s, ov = _profile_stats(profile, a, b)
            seg = Segment(a, b, kind, d, s, ov, "profile")
            sel = np.flatnonzero(clean & (chainage_m >= a) & (chainage_m < b))
            if kind == "straight" and len(sel) >= 50:
                pick = (
                    sel
                    if len(sel) <= _MAX_FIT_POINTS
                    else rng.choice(sel, _MAX_FIT_POINTS, replace=False)
                )
                mid = 0.5 * (a + b)
                m = int(np.argmin(np.abs(centerline.chainage_m - mid)))
                init = (
                    centerline.point_at(np.array([mid]))[0],
                    centerline.tangent[m],
                    d / 2
                    if np.isfinite(d)
                    else float(
                        np.median(
                            np.linalg.norm(points_map[pick] - centerline.points_map[m], axis=1)
                        )
                    ),
                )
                try:
                    fit = fit_cylinder(points_map[pick], init=init)
                except EstimationError as err:
                    notes.append(
                        f"segment {a:.2f}-{b:.2f} m: cylinder fit failed ({err}); profile median used"
                    )
                else:
                    seg = Segment(
                        a,
                        b,
                        kind,
                        2 * fit.radius_m,
                        2 * fit.radius_sigma_m,
                        ov,
                        "cylinder_fit",
                        fit.point,
                        fit.direction,
                        {"fit_rmse_m": fit.rmse_m, "fit_points": float(len(pick))},
                    )
            segs.append(seg)
    e2, n, m = residual_sums(segs, points_map, chainage_m, clean)
    rmse = float(np.sqrt(e2 / (n - 5 * m))) if n > 5 * m else float("nan")
    return segs, rmse, notes


def residual_sums(
    segments: list[Segment],
    points_map: FloatArray,
    chainage_m: FloatArray,
    clean: NDArray[np.bool_],
) -> tuple[float, int, int]:
    """Σ e², point count and number of cylinders of the clean points' residuals.

    ``e = ‖(P − P₀) × d‖ − R`` against each straight segment's axis for the
    ``clean`` points whose ``chainage_m`` lies in it; the mission's σ0 is
    ``√(Σe² / (n − 5m))`` (five parameters a cylinder; the parts of one
    estimator piece, same ``piece_index``, share one cylinder).
    """
    e2, n = 0.0, 0
    cylinders: set[object] = set()
    for i, seg in enumerate(segments):
        if seg.kind != "straight" or seg.axis_point is None or seg.axis_direction is None:
            continue
        inside = clean & (chainage_m >= seg.start_m) & (chainage_m < seg.end_m)
        e = cylinder_residuals(
            points_map[inside], seg.axis_point, seg.axis_direction, seg.diameter_m / 2
        )
        e2, n = e2 + float(np.sum(e**2)), n + int(inside.sum())
        cylinders.add(seg.details.get("piece_index", ("segment", i)))
    return e2, n, len(cylinders)


def mission_diameter(segments: list[Segment], shared_sigma_m: float = 0.0) -> tuple[float, float]:
    """Length-weighted diameter ``Σ w_i d_i`` of the straight segments and its 1σ (m); NaN if there is none.

    Segments with the same ``piece_index`` in their details (the parts of one
    estimator piece) are one estimate of their summed length.

    Each segment's σ_i holds an independent part and ``shared_sigma_m`` (σ_s,
    a diameter error common to the whole mission, e.g. twice
    ``estimator.radius_sigma_systematic_m``), so
    ``σ² = Σ w_i² (σ_i² − σ_s²) + σ_s²``: the shared part is not averaged away.
    """
    straight = [s for s in segments if s.kind == "straight" and np.isfinite(s.diameter_m)]
    if not straight:
        return float("nan"), float("nan")
    estimates: dict[object, list[Segment]] = {}  # the parts of one estimator piece are one estimate
    for i, s in enumerate(straight):
        estimates.setdefault(s.details.get("piece_index", ("segment", i)), []).append(s)
    length = np.array([sum(s.end_m - s.start_m for s in g) for g in estimates.values()])
    w = length / length.sum()
    d = np.array([np.mean([s.diameter_m for s in g]) for g in estimates.values()])  # equal in a piece
    sig = np.array([max(s.sigma_m for s in g) for g in estimates.values()])
    independent = np.clip(sig**2 - shared_sigma_m**2, 0.0, None)
    return float(w @ d), float(np.sqrt(np.sum(w**2 * independent) + shared_sigma_m**2))
