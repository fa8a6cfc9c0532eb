"""Compare pipeslam's cylinder fits with cylfit 0.1.0 and pyransac3d on real and simulated clouds.

Usage::

    .venv/bin/python scripts/compare_fitters.py [--seeds 5] [--markdown FILE]

Cases: PCL's mug scan (reference: PCL's tutorial cylinder), a 45 cm pipe seen
by a forward-looking MID-70-like LiDAR with range-dependent noise, and a
300 mm pipe with a deposit on its floor (a flat fill over part of the length).
Methods: ``pipeslam`` (robust weighted LM via ``find_cylinder``; on the
LiDAR case with the per-point radial σ), ``pipeslam-paper`` (the paper's
unweighted LM on the same selected points), ``cylfit`` (``fit_cylinder`` with
its defaults) and ``pyransac3d`` (``Cylinder().fit`` with a threshold of
3× the case's noise and 1000 iterations, since its 0.2 m default and
10 000 iterations do not suit these scales).  A missing package is skipped.
Reports radius error, axis angle error and wall-clock time per fit.
"""

from __future__ import annotations

import argparse
import importlib.util
import random
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeslam.analysis.segmentation import find_cylinder
from pipeslam.cylinder import axis_frame, fit_cylinder, fit_cylinder_paper
from pipeslam.io.atomic import write_text
from pipeslam.io.clouds import read_cloud

MUG = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "real" / "pcl" / "table_scene_mug_stereo_textured.pcd"


@dataclass
class Case:
    name: str
    points: np.ndarray
    radius_m: float
    direction: np.ndarray
    radius_range: tuple[float, float] | None
    noise_m: float
    sigmas: np.ndarray | None = None


@dataclass
class Row:
    case: str
    method: str
    radius_error_mm: list[float]
    angle_error_deg: list[float]
    seconds: list[float]
    note: str = ""


def lidar_pipe(rng: np.random.Generator, n: int = 20000) -> Case:
    """A 45 cm pipe along x; a sensor 4 cm off axis looks forward (70.4° cone)."""
    radius, sensor = 0.225, np.array([0.0, 0.04, -0.03])
    ct = rng.uniform(np.cos(np.radians(35.2)), 1.0, 3 * n)
    az = rng.uniform(0, 2 * np.pi, 3 * n)
    rays = np.column_stack([ct, np.sqrt(1 - ct**2) * np.cos(az), np.sqrt(1 - ct**2) * np.sin(az)])
    a = np.sum(rays[:, 1:] ** 2, axis=1)
    b = 2 * rays[:, 1:] @ sensor[1:]
    c = sensor[1:] @ sensor[1:] - radius**2
    s = (-b + np.sqrt(b**2 - 4 * a * c)) / (2 * a)
    keep = s < 8.0
    rays, s = rays[keep][:n], s[keep][:n]
    truth = sensor + s[:, None] * rays
    sigma_range = 0.005 + 0.0025 * s  # m
    normal = np.column_stack([np.zeros(len(s)), truth[:, 1:] / radius])
    sigma_radial = sigma_range * np.abs(np.sum(rays * normal, axis=1))
    points = truth + (sigma_range * rng.standard_normal(len(s)))[:, None] * rays
    return Case(
        "45 cm pipe, MID-70-like LiDAR",
        points,
        radius,
        np.array([1.0, 0, 0]),
        (0.1, 0.4),
        0.01,
        sigma_radial,
    )


def deposit_pipe(rng: np.random.Generator, n: int = 20000) -> Case:
    """A 300 mm pipe (axis oblique) with a 4 cm deep flat deposit over 1 m of its 3 m floor."""
    radius, depth, noise = 0.15, 0.04, 0.002
    direction = np.array([1.0, 0.3, 0.1]) / np.linalg.norm([1.0, 0.3, 0.1])
    T = axis_frame([1.0, 2.0, 0.5], direction)
    t = rng.uniform(0, 3.0, n)
    ang = rng.uniform(0, 2 * np.pi, n)
    local = np.column_stack([t, radius * np.cos(ang), radius * np.sin(ang)])
    floor = -radius + depth
    on_deposit = (t > 1.0) & (t < 2.0) & (local[:, 2] < floor)
    local[on_deposit, 2] = floor  # the deposit's flat top replaces the wall below it
    local[:, 1:] += noise * rng.standard_normal((n, 2))
    points = local @ T[:3, :3].T + T[:3, 3]
    return Case("300 mm pipe with a deposit", points, radius, direction, (0.05, 0.3), noise)


def mug() -> Case:
    points, _ = read_cloud(MUG)
    direction = np.array([0.20495, -0.721649, -0.661225])
    return Case(
        "PCL mug (vs PCL's answer)",
        points,
        0.0396354,
        direction / np.linalg.norm(direction),
        (0.0, 0.1),
        0.001,
    )


def pipeslam_fit(case: Case) -> tuple[np.ndarray, float]:
    if case.sigmas is not None:  # a clean pipe scan: the weighted fit straight away
        fit = fit_cylinder(case.points, sigmas=case.sigmas, radius_range=case.radius_range)
    else:
        fit = find_cylinder(case.points, radius_range=case.radius_range).fit
    return fit.direction, fit.radius_m


def pipeslam_paper(case: Case) -> tuple[np.ndarray, float]:
    search = find_cylinder(case.points, radius_range=case.radius_range)
    selected = case.points[search.indices]
    fit = fit_cylinder_paper(selected, init=search.fit)
    return fit.direction, fit.radius_m


def cylfit_fit(case: Case) -> tuple[np.ndarray, float]:
    import cylfit

    model = cylfit.fit_cylinder(case.points)
    return np.asarray(model.axis_direction), float(model.radius)


def pyransac3d_fit(case: Case) -> tuple[np.ndarray, float]:
    import pyransac3d

    random.seed(0)
    _center, axis, radius, _ = pyransac3d.Cylinder().fit(
        case.points, thresh=3 * case.noise_m, maxIteration=1000
    )
    return np.asarray(axis, dtype=float), float(radius)


METHODS: dict[str, tuple[Callable[[Case], tuple[np.ndarray, float]], str | None]] = {
    "pipeslam": (pipeslam_fit, None),
    "pipeslam-paper": (pipeslam_paper, None),
    "cylfit": (cylfit_fit, "cylfit"),
    "pyransac3d": (pyransac3d_fit, "pyransac3d"),
}


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    c = abs(float(np.dot(a, b))) / float(np.linalg.norm(a) * np.linalg.norm(b))
    return float(np.degrees(np.arccos(min(1.0, c))))


def run(seeds: int) -> list[Row]:
    rows: list[Row] = []
    cases: list[list[Case]] = [[mug()]]
    cases += [
        [make(np.random.default_rng(s)) for s in range(seeds)]
        for make in (lidar_pipe, deposit_pipe)
    ]
    for draws in cases:
        for method, (fn, package) in METHODS.items():
            if package is not None and importlib.util.find_spec(package) is None:
                continue
            row = Row(draws[0].name, method, [], [], [])
            for case in draws:
                start = time.perf_counter()
                try:
                    direction, radius = fn(case)
                except Exception as err:  # a third-party fitter failing is a result to report
                    row.note = f"{type(err).__name__}: {err}"[:60]
                    continue
                row.seconds.append(time.perf_counter() - start)
                row.radius_error_mm.append(1e3 * (radius - case.radius_m))
                row.angle_error_deg.append(angle_deg(direction, case.direction))
            rows.append(row)
    return rows


def markdown(rows: list[Row], seeds: int) -> str:
    lines = [
        "| case | method | radius error mm (mean, max abs) | axis error ° (mean, max) | time s | note |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        if r.radius_error_mm:
            err = np.asarray(r.radius_error_mm)
            ang = np.asarray(r.angle_error_deg)
            cells = (
                f"{err.mean():+.3g}, {np.abs(err).max():.3g}",
                f"{ang.mean():.3g}, {ang.max():.3g}",
                f"{np.mean(r.seconds):.2f}",
            )
        else:
            cells = ("failed", "failed", "-")
        lines.append(f"| {r.case} | {r.method} | {cells[0]} | {cells[1]} | {cells[2]} | {r.note} |")
    lines.append("")
    lines.append(f"Simulated cases: {seeds} seeded draws each; the mug: one real scan.")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5, help="draws per simulated case")
    parser.add_argument("--markdown", type=Path, help="also write the table to this file")
    args = parser.parse_args()
    table = markdown(run(args.seeds), args.seeds)
    if args.markdown:
        write_text(args.markdown, table)
    print(table, end="")


if __name__ == "__main__":
    main()
