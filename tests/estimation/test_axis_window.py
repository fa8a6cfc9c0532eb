"""The axis-fit window ahead of a keyframe, cut short where the wall bends inside it."""

from __future__ import annotations

import numpy as np

from pipeslam.cylinder import fit_cylinder
from pipeslam.estimation.axis_window import straight_window

_R = 0.15
_SIGMA = 0.003


def _wall(rng: np.random.Generator, kink_x: float | None, deflection_deg: float, n: int = 4000) -> np.ndarray:
    """Wall points (n, 3) of a pipe along base x from x = 0 to 1.5 m, 0.09 m above the base,
    turning by ``deflection_deg`` in yaw at ``kink_x`` (None: straight), radial noise ``_SIGMA``."""
    s = rng.uniform(0.0, 1.5, n)
    phi = rng.uniform(-np.pi, np.pi, n)
    r = _R + _SIGMA * rng.standard_normal(n)
    pts = np.column_stack([s, r * np.cos(phi), 0.09 + r * np.sin(phi)])
    if kink_x is not None:
        a = np.radians(deflection_deg)
        past = s > kink_x
        u = s[past] - kink_x
        lateral = pts[past, 1]
        pts[past, 0] = kink_x + u * np.cos(a) - lateral * np.sin(a)
        pts[past, 1] = u * np.sin(a) + lateral * np.cos(a)
    return pts


def _fit_yaw_deg(points: np.ndarray) -> float:
    d = fit_cylinder(points, sigmas=np.full(len(points), _SIGMA)).direction
    d = d if d[0] > 0 else -d
    return float(np.degrees(np.arctan2(d[1], d[0])))


def test_a_straight_pipe_keeps_the_whole_window() -> None:
    """10 seeded straight pipes: the whole window every time (no false cut at 3σ)."""
    rng = np.random.default_rng(21)
    for _ in range(10):
        pts = _wall(rng, None, 0.0)
        mask = straight_window(pts, np.full(len(pts), _SIGMA), (0.0, 1.5), min_points=200, floor_rad=1e-3)
        assert mask.all()


def test_a_deflected_joint_in_the_far_half_is_cut_off_and_the_axis_is_the_near_one() -> None:
    """A 2° joint 1.0 m ahead: the window stops at its middle, and the axis fitted there is the
    near pipe's (yaw within 0.1°) where the whole window's fit leans toward the far pipe by over 0.3°."""
    rng = np.random.default_rng(22)
    for _ in range(3):
        pts = _wall(rng, 1.0, 2.0)
        mask = straight_window(pts, np.full(len(pts), _SIGMA), (0.0, 1.5), min_points=200, floor_rad=1e-3)
        assert np.array_equal(mask, pts[:, 0] <= 0.75)
        assert abs(_fit_yaw_deg(pts[mask])) < 0.1
        assert _fit_yaw_deg(pts) > 0.3


def test_too_few_points_in_a_half_keep_the_window() -> None:
    rng = np.random.default_rng(23)
    pts = _wall(rng, 1.0, 2.0, n=300)
    mask = straight_window(pts, np.full(len(pts), _SIGMA), (0.0, 1.5), min_points=200, floor_rad=1e-3)
    assert mask.all()
