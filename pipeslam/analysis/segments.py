"""Pipe segments (straight, bend, junction), the mission diameter and the cylinder RMSE.

Where the estimator delivered pieces, each piece is a segment with its own
radius ± σ and axis.  Otherwise the chainage span is cut at the bends and
junctions found, straight runs are cut at the joint gaps (pipe pieces) and
into parts of at most ``segment_max_length_m`` (a long run's axis is not one
straight line), and every straight part is fitted with a robust cylinder
(:func:`pipeslam.cylinder.fit_cylinder`, started from the centreline) on its
non-anomalous points; bends and junctions get the median of their profile
diameters (σ = 1.2533 · 1.4826 · MAD / √n).

The mission diameter is the length-weighted mean of the straight segments,
σ = sqrt(Σ (wᵢ σᵢ)²) with wᵢ = Lᵢ / ΣL (segments independent).  The RMSE is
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
from pipeslam.analysis.profile import Profile
from pipeslam.cylinder import cylinder_residuals, fit_cylinder
from pipeslam.errors import EstimationError
from pipeslam.products import PieceEstimate

__all__ = ["Segment", "build_segments", "mission_diameter", "residual_sums"]

FloatArray = NDArray[np.floating[Any]]
_MAX_FIT_POINTS = 20000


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


def _split(
    spans: list[tuple[float, float, str]], joints: list[float], max_length_m: float
) -> list[tuple[float, float, str]]:
    """Straight spans cut at the joints (pipe pieces) and into equal parts of at most ``max_length_m``."""
    out: list[tuple[float, float, str]] = []
    for a, b, kind in spans:
        if kind != "straight":
            out.append((a, b, kind))
            continue
        edges = [a, *sorted(j for j in joints if a < j < b), b]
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
    if pieces:
        for p in pieces:
            _, _, ov = _profile_stats(profile, p.start_m, p.end_m)
            segs.append(
                Segment(
                    p.start_m,
                    p.end_m,
                    p.kind,
                    2 * p.radius_m,
                    2 * p.radius_sigma_m,
                    ov,
                    "estimator",
                    p.T_map_axis[:3, 3].copy(),
                    p.T_map_axis[:3, 0].copy(),
                )
            )
    else:
        lo, hi = float(np.min(chainage_m)), float(np.max(chainage_m))
        rng = np.random.default_rng(seed)
        spans = _cuts([f for f in features if f.kind in ("bend", "junction")], lo, hi)
        joints = [f.chainage_m for f in features if f.kind == "joint_gap"]
        for a, b, kind in _split(spans, joints, max_length_m):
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
    """Σ e², point count and number of straight segments of the clean points' cylinder residuals.

    ``e = ‖(P − P₀) × d‖ − R`` against each straight segment's axis for the
    ``clean`` points whose ``chainage_m`` lies in it; the mission's σ0 is
    ``√(Σe² / (n − 5m))`` (five parameters a cylinder).
    """
    e2, n, m = 0.0, 0, 0
    for seg in segments:
        if seg.kind != "straight" or seg.axis_point is None or seg.axis_direction is None:
            continue
        inside = clean & (chainage_m >= seg.start_m) & (chainage_m < seg.end_m)
        e = cylinder_residuals(
            points_map[inside], seg.axis_point, seg.axis_direction, seg.diameter_m / 2
        )
        e2, n, m = e2 + float(np.sum(e**2)), n + int(inside.sum()), m + 1
    return e2, n, m


def mission_diameter(segments: list[Segment], shared_sigma_m: float = 0.0) -> tuple[float, float]:
    """Length-weighted diameter ``Σ w_i d_i`` of the straight segments and its 1σ (m); NaN if there is none.

    Each segment's σ_i holds an independent part and ``shared_sigma_m`` (σ_s,
    a diameter error common to the whole mission, e.g. twice
    ``estimator.radius_sigma_systematic_m``), so
    ``σ² = Σ w_i² (σ_i² − σ_s²) + σ_s²``: the shared part is not averaged away.
    """
    straight = [s for s in segments if s.kind == "straight" and np.isfinite(s.diameter_m)]
    if not straight:
        return float("nan"), float("nan")
    length = np.array([s.end_m - s.start_m for s in straight])
    w = length / length.sum()
    d = np.array([s.diameter_m for s in straight])
    independent = np.clip(np.array([s.sigma_m for s in straight]) ** 2 - shared_sigma_m**2, 0.0, None)
    return float(w @ d), float(np.sqrt(np.sum(w**2 * independent) + shared_sigma_m**2))
