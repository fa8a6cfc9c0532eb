"""``analyze``: from an estimator's products to profile, deviations, anomalies and segments.

The recipe:

1. trace the centreline from the map (:mod:`~pipeslam.analysis.centerline`);
2. give each map point its chainage, clock angle and radius ρ;
   (steps 1–3 run twice when step 3 flags anything: the axis is re-traced
   without the anomalous points, which a long deposit would otherwise lift)
3. fit the clean section per profile slice, compute each point's deviation,
   unroll the wall and find anomalies; mask the anomalous cells and refit,
   ``reference_iterations`` times (the reference is the running median of the
   sections over ``reference_slices``; after the first, unmasked pass each
   slice keeps its own centre) (:mod:`~pipeslam.analysis.deviation`,
   :mod:`~pipeslam.analysis.anomalies`); bends are found on each traced
   axis first: the wall inside a bend is neither reported nor masked;
4. joint gaps on fine rings (:mod:`~pipeslam.analysis.joints`; none inside
   a junction's opening, whose branch also steps outward all round, nor in
   a bend), bends from the centreline (:mod:`~pipeslam.analysis.bends`); an open
   end where the far limit of view stops advancing with the robot (needs
   ``point_pose_index``; :func:`~pipeslam.analysis.ends.open_end`);
5. the profile (masked inside bends), segments, mission diameter and RMSE
   (:mod:`~pipeslam.analysis.profile`, :mod:`~pipeslam.analysis.segments`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pipeslam.analysis.anomalies import (
    Anomaly,
    WallPoints,
    detect_wall_anomalies,
    survey_span,
    within_bend,
)
from pipeslam.analysis.bends import bends_within_pipe, detect_bends
from pipeslam.analysis.centerline import (
    Centerline,
    WallCoordinates,
    build_centerline,
    project_points,
)
from pipeslam.analysis.deviation import (
    SliceSections,
    WallGrid,
    fit_sections,
    reference_radius,
    wall_grid,
)
from pipeslam.analysis.ends import open_end
from pipeslam.analysis.joints import detect_joints, joint_geometry
from pipeslam.analysis.profile import Profile, compute_profile
from pipeslam.analysis.segments import Segment, build_segments, mission_diameter
from pipeslam.config import AnalysisConfig, PipeslamConfig
from pipeslam.errors import InputError
from pipeslam.products import RunProducts

__all__ = ["PipeAnalysis", "analyze"]

FloatArray = NDArray[np.floating[Any]]


@dataclass(slots=True)
class PipeAnalysis:
    """Everything the report needs about the pipe.

    ``coords`` and ``deviation_m`` / ``anomalous`` are per map point (N,);
    ``deviation_m`` is ρ_ref − ρ (m, + into the pipe); ``noise_sigma_m`` is the
    robust spread of the smoothed wall grid (the detection noise floor).
    ``diameter_m`` / ``diameter_sigma_m`` are the mission's length-weighted
    straight-segment diameter and its 1σ.
    """

    centerline: Centerline
    coords: WallCoordinates
    deviation_m: FloatArray
    anomalous: NDArray[np.bool_]
    sections: SliceSections
    grid: WallGrid
    profile: Profile
    anomalies: list[Anomaly]
    segments: list[Segment]
    diameter_m: float
    diameter_sigma_m: float
    rmse_m: float
    noise_sigma_m: float
    notes: list[str] = field(default_factory=list)


def _cell_of(
    grid: WallGrid, chainage_m: FloatArray, clock_deg: FloatArray
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    n_s, n_c = grid.deviation_m.shape
    i = np.clip(np.floor((chainage_m - grid.s0_m) / grid.step_m).astype(np.int64), 0, n_s - 1)
    j = np.floor(clock_deg / grid.clock_step_deg).astype(np.int64) % n_c
    return i, j


@dataclass(slots=True)
class _Passes:
    sections: SliceSections
    deviation: FloatArray
    grid: WallGrid
    wall: list[Anomaly]
    flagged: NDArray[np.bool_]
    mask: NDArray[np.bool_]
    sigma: float
    point_sigma: float
    radius: float  # the clean wall's median mean radius (m)


def _wall_passes(
    wc: WallCoordinates, mask: NDArray[np.bool_], cfg: AnalysisConfig, bends: list[Anomaly]
) -> _Passes:
    """Clean-wall fit, deviations, grid and anomalies, refitted with the anomalies masked."""
    premasked = not mask.all()
    for it in range(cfg.reference_iterations + 1):
        sections = fit_sections(
            wc.chainage_m,
            wc.clock_deg,
            wc.rho_m,
            step_m=cfg.profile_step_m,
            order=cfg.wall_harmonics,
            mask=mask,
            min_points=cfg.min_points_per_slice,
            reference_slices=cfg.reference_slices,
            local_centre=it > 0 or premasked,
        )
        deviation = reference_radius(sections, wc.chainage_m, wc.clock_deg) - wc.rho_m
        grid = wall_grid(
            wc.chainage_m,
            wc.clock_deg,
            deviation,
            step_m=cfg.grid_step_m,
            clock_step_deg=cfg.grid_clock_deg,
        )
        clean = deviation[mask & np.isfinite(deviation)]
        point_sigma = (
            float(1.4826 * np.median(np.abs(clean - np.median(clean)))) if clean.size else 0.0
        )
        radius = float(np.nanmedian(sections.reference[:, 0]))
        points = WallPoints(wc.chainage_m, wc.clock_deg, deviation)
        wall, flagged, sigma = detect_wall_anomalies(
            grid, cfg, point_sigma, bends, radius, points
        )
        i, j = _cell_of(grid, wc.chainage_m, wc.clock_deg)
        mask = ~flagged[i, j]
    return _Passes(sections, deviation, grid, wall, flagged, mask, sigma, point_sigma, radius)


def analyze(products: RunProducts, config: PipeslamConfig) -> PipeAnalysis:
    """Profile, deviations, anomalies and segments of one run (see module docstring).

    Raises :class:`InputError` if the products hold no usable map and
    :class:`~pipeslam.errors.EstimationError` if the pipe axis cannot be traced.
    """
    cfg = config.analysis
    pts = np.asarray(products.points_map, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"points_map must have shape (N, 3), got {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise InputError(
            f"points_map holds {int((~np.isfinite(pts)).any(axis=1).sum())} non-finite points"
        )
    trace: dict[str, Any] = {
        "station_step_m": cfg.station_step_m,
        "slice_m": cfg.centerline_slice_m,
        "smooth_slices": cfg.centerline_smooth_slices | 1,
        "iterations": cfg.centerline_iterations,
        "min_points": cfg.min_points_per_slice,
    }
    positions = products.trajectory.positions
    cl = build_centerline(positions, pts, **trace)
    wc = project_points(cl, pts)
    bends = detect_bends(cl, cfg)  # first: the wall inside a bend is not examined for defects
    passes = _wall_passes(wc, np.ones(len(pts), dtype=bool), cfg, bends)
    if not passes.mask.all():  # re-trace the axis without the defects (a long deposit moves it)
        cl = build_centerline(positions, pts, mask=passes.mask, init=cl, **trace)
        wc = project_points(cl, pts)
        bends = detect_bends(cl, cfg)
        passes = _wall_passes(wc, passes.mask, cfg, bends)
    sections, deviation, grid, wall, flagged = (
        passes.sections,
        passes.deviation,
        passes.grid,
        passes.wall,
        passes.flagged,
    )
    mask, sigma = passes.mask, passes.sigma
    joints = detect_joints(
        wc.chainage_m,
        wc.clock_deg,
        deviation,
        passes.point_sigma,
        survey_span(grid),
        cfg,
        None  # each point's viewing pose, as chainage: a standstill's pile is one view
        if products.point_pose_index is None
        else project_points(cl, positions).chainage_m[products.point_pose_index],
        passes.radius,
    )
    openings = [(a.start_m, a.end_m) for a in wall if a.kind == "junction"]
    joints = [
        jt
        for jt in joints
        if not any(lo <= jt.chainage_m <= hi for lo, hi in openings)
        and not within_bend(jt.chainage_m, bends)
    ]
    wall += joint_geometry(joints, sections, cl)
    notes: list[str] = []
    if products.point_pose_index is None:
        notes.append(
            "no point_pose_index: an open pipe end cannot be told from the end of the view"
        )
    elif not any(a.kind == "end" for a in wall):
        s_pose = project_points(cl, products.trajectory.positions).chainage_m
        end = open_end(grid, wc.chainage_m, products.point_pose_index, s_pose, cfg.end_min_travel_m)
        wall += [end] if end is not None else []
    bends = bends_within_pipe(bends, [a.chainage_m for a in wall if a.kind == "end"])
    profile = compute_profile(sections, grid, flagged, bends)
    anomalies = sorted(wall + bends, key=lambda a: a.chainage_m)
    segments, rmse, segment_notes = build_segments(
        products.pieces, anomalies, profile, cl, pts, wc.chainage_m, mask, cfg.segment_max_length_m
    )
    diameter, diameter_sigma = mission_diameter(segments, 2.0 * config.estimator.radius_sigma_systematic_m)
    return PipeAnalysis(
        centerline=cl,
        coords=wc,
        deviation_m=deviation,
        anomalous=~mask,
        sections=sections,
        grid=grid,
        profile=profile,
        anomalies=anomalies,
        segments=segments,
        diameter_m=diameter,
        diameter_sigma_m=diameter_sigma,
        rmse_m=rmse,
        noise_sigma_m=sigma,
        notes=notes + segment_notes,
    )
