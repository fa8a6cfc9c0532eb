"""Ground truth of a simulated mission as ``truth.json`` holds it (schema in docs/architecture.md).

Everything is in the map frame (origin = first base pose, z up, x = horizontal
projection of the first base x axis) and in chainage: metres along the pipe
axis from the axis point nearest the first pose (= pipe station − ``start_m``).
Clock angles are degrees, 0 at the top, clockwise looking along travel.
Depths are positive into the pipe (a joint gap, which opens outwards, has a
negative depth).  Times are UNIX seconds, as in the recording and truth.tum.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pipeslam.geometry import transform_points
from pipeslam.sim.pipe import Pipe
from pipeslam.sim.pipe_spec import BendSpec

__all__ = ["anomalies_truth", "centerline_truth", "pieces_truth", "straight_diameter"]


def pieces_truth(pipe: Pipe, origin_m: float) -> list[dict[str, Any]]:
    """One entry per piece: kind, chainage span, diameter (start and end), ovality, bend."""
    out = []
    for i, (row, spec) in enumerate(zip(pipe.pieces, pipe.piece_specs, strict=True)):
        bend = isinstance(spec, BendSpec)
        out.append({
            "index": i, "kind": spec.kind,
            "start_m": round(float(row[0] - origin_m), 9), "end_m": round(float(row[1] - origin_m), 9),
            "diameter_m": float(2 * row[2]), "diameter_end_m": float(2 * row[3]),
            "ovality": float(row[4]), "ovality_clock_deg": float(np.degrees(row[5]) % 360),
            "bend_angle_deg": spec.angle_deg if bend else None,
            "bend_radius_m": spec.radius_m if bend else None,
            "bend_direction_clock_deg": spec.direction_clock_deg % 360 if bend else None,
        })
    return out


def straight_diameter(pipe: Pipe) -> float:
    """Length-weighted mean diameter of the straight pieces (as report.json's ``diameter``)."""
    rows = np.array([r for r, k in zip(pipe.pieces, pipe.piece_kinds, strict=True) if k == "straight"])
    if rows.size == 0:
        rows = pipe.pieces
    length = rows[:, 1] - rows[:, 0]
    return float(np.sum(length * (rows[:, 2] + rows[:, 3])) / np.sum(length))


def anomalies_truth(pipe: Pipe, origin_m: float, end_kind: str) -> list[dict[str, Any]]:
    """Dents, obstacles, deposits, joint gaps, bends, junctions and the end, by chainage."""
    out: list[dict[str, Any]] = []

    def add(kind: str, station: float, clock: float, depth: float, length: float, width: float, **extra: Any) -> None:
        out.append({"kind": kind, "chainage_m": round(float(station - origin_m), 9), "clock_deg": float(clock % 360),
                    "depth_m": float(depth), "length_m": float(length), "width_deg": float(width), **extra})

    for a in pipe.anomalies:
        width = a.width_deg
        if a.kind == "deposit":
            R = float(pipe.nominal_radius(np.array([a.station_m]))[0])
            width = float(np.degrees(2 * np.arccos(max(-1.0, 1 - a.depth_m / R))))
        add(a.kind, a.station_m, a.clock_deg, a.depth_m, a.length_m, width)
    for j in pipe.joints:
        if j.gap_m > 0 or j.offset_m > 0 or j.deflection_deg > 0:
            add("joint_gap", j.station_m, 0.0, -j.gap_depth_m, j.gap_m, 360.0,
                deflection_deg=j.deflection_deg, deflection_clock_deg=j.deflection_clock_deg % 360,
                offset_m=j.offset_m, offset_clock_deg=j.offset_clock_deg % 360)
    for row, spec in zip(pipe.pieces, pipe.piece_specs, strict=True):
        if isinstance(spec, BendSpec):
            add("bend", (row[0] + row[1]) / 2, spec.direction_clock_deg, 0.0, row[1] - row[0], 360.0,
                angle_deg=spec.angle_deg, radius_m=spec.radius_m)
    for st, clk, rb, _depth in pipe.junctions:
        R = float(pipe.nominal_radius(np.array([st]))[0])
        add("junction", st, np.degrees(clk), 0.0, 2 * rb, np.degrees(2 * np.arcsin(min(rb / R, 1.0))))
    add("end", pipe.length_m, 0.0, 0.0, 0.0, 360.0, end=end_kind)
    out.sort(key=lambda a: a["chainage_m"])
    return out


def centerline_truth(pipe: Pipe, origin_m: float, T_map_W: np.ndarray, step_m: float = 0.05) -> dict[str, Any]:
    """The axis every ``step_m`` in the map frame, with chainage."""
    s = np.append(np.arange(0.0, pipe.length_m, step_m), pipe.length_m)
    c, _, _, _ = pipe.centerline.frame(s)
    xyz = transform_points(T_map_W, c)
    return {"chainage_m": np.round(s - origin_m, 9).tolist(), "xyz": np.round(xyz, 9).tolist()}
