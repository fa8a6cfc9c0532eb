"""A ring keyframe built from raw frames: one batch, points placed in the middle frame's base."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "frontend"))
from test_ring_forward_model import PIPE_RADIUS_M, cast_ring, ring_config

from pipeslam.estimation.ring_keyframes import build_ring_keyframe, start_fit
from pipeslam.frontend.ring import RingFrontend
from pipeslam.types import RingFrame

N_ANGLES = 360
THETA = np.linspace(0.0, 2.0 * np.pi, N_ANGLES, endpoint=False)
OFFSET = np.array([0.004, -0.003])  # sensor minus axis, ring frame y, z
SPEED_MPS = 0.05
REFLECTION = slice(40, 75)


def _poses_at(t_ns: np.ndarray) -> np.ndarray:
    """The base moving along map x at SPEED_MPS, level, from the origin at t = 0."""
    T = np.tile(np.eye(4), (len(np.atleast_1d(t_ns)), 1, 1))
    T[:, 0, 3] = SPEED_MPS * np.atleast_1d(t_ns) * 1e-9
    return T


def _frames(rng: np.random.Generator, n: int) -> list[RingFrame]:
    radius = np.full(N_ANGLES, PIPE_RADIUS_M)
    radius[REFLECTION] *= 1.4
    r_c, _ = cast_ring(THETA, radius, OFFSET)
    return [
        RingFrame(int(k * 66_666_667), r_c + rng.normal(0.0, 0.3, N_ANGLES), THETA.copy())
        for k in range(n)
    ]


def test_points_land_on_the_pipe_in_the_middle_frames_base() -> None:
    rng = np.random.default_rng(11)
    frontend = RingFrontend(ring_config())
    frames = _frames(rng, 9)
    kf = build_ring_keyframe(frontend, frames, _poses_at, None)
    assert kf is not None and kf.n_frames == 9 and kf.t_ns == frames[4].t_ns
    # reflections are gone: every kept point is wall (no obstacle here), 9 frames × (360 − 35)
    assert len(kf.points_base) == 9 * (N_ANGLES - 35) and kf.wall.all()
    # the pipe axis is the base x axis shifted by −offset; base == ring frame (no extrinsic)
    rho = np.hypot(kf.points_base[:, 1] + OFFSET[0], kf.points_base[:, 2] + OFFSET[1])
    assert np.abs(rho - PIPE_RADIUS_M).max() < 6 * kf.sigma_m.max()
    # frames spread along x by the travel between them: the middle frame's ring sits at the mean x
    x_by_frame = kf.points_base[:, 0].reshape(9, -1).mean(axis=1)
    np.testing.assert_allclose(np.diff(x_by_frame), SPEED_MPS * 66_666_667e-9, atol=2e-5)
    assert abs(x_by_frame[4] - x_by_frame.mean()) < 1e-4


def test_sigmas_are_the_wall_normal_part_of_the_radius_noise() -> None:
    rng = np.random.default_rng(12)
    frontend = RingFrontend(ring_config())
    kf = build_ring_keyframe(frontend, _frames(rng, 3), _poses_at, None)
    assert kf is not None
    # σ = σ_rc·|n·g| with g = ∂P/∂r_c: compare with a finite difference of the triangulation
    from pipeslam.frontend.ring_triangulation import triangulate_with_gradient

    r_c, _ = cast_ring(THETA, PIPE_RADIUS_M, OFFSET)
    h = 1e-3
    dP = (
        triangulate_with_gradient(r_c + h, THETA, frontend.calib)[0]
        - triangulate_with_gradient(r_c - h, THETA, frontend.calib)[0]
    ) / (2 * h)
    P = triangulate_with_gradient(r_c, THETA, frontend.calib)[0]
    n = np.column_stack(
        [np.zeros(N_ANGLES), P[:, 1], P[:, 2]]
    )  # default guess: base x through the origin
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    expected = 0.3 * np.abs(np.sum(n * dP, axis=1))
    keep = np.ones(N_ANGLES, dtype=bool)
    keep[REFLECTION] = False
    got = kf.sigma_m[: keep.sum()]  # the first frame, in ring order (θ from −π)
    order = np.argsort(np.where(THETA > np.pi, THETA - 2 * np.pi, THETA)[keep], kind="stable")
    np.testing.assert_allclose(np.sort(got), np.sort(expected[keep][order]), rtol=0.02)


def test_fit_subsample_is_even_and_capped() -> None:
    rng = np.random.default_rng(13)
    frontend = RingFrontend(ring_config("frontend.ring.keyframe_fit_max_points=500"))
    kf = build_ring_keyframe(frontend, _frames(rng, 6), _poses_at, None)
    assert kf is not None
    assert 0 < kf.fit.sum() <= 500 and not (kf.fit & ~kf.wall).any()
    per_frame = kf.fit.reshape(6, -1).sum(axis=1)  # every frame keeps its share
    assert per_frame.min() >= per_frame.max() - 1


def test_no_keyframe_without_usable_frames() -> None:
    frontend = RingFrontend(ring_config())
    dark = [RingFrame(k, np.full(N_ANGLES, np.nan), THETA.copy()) for k in range(3)]
    assert build_ring_keyframe(frontend, dark, _poses_at, None) is None
    assert frontend.counts["skipped_no_laser"] == 3


def test_the_rings_own_walls_start_the_axis_fit() -> None:
    rng = np.random.default_rng(14)
    frontend = RingFrontend(ring_config())
    kf = build_ring_keyframe(frontend, _frames(rng, 9), _poses_at, None)
    assert kf is not None
    point, direction, radius = kf.axis_start  # the middle frame's wall: near the true axis already
    assert abs(radius - PIPE_RADIUS_M) < 1e-4 and direction[0] > 0.999
    np.testing.assert_allclose(point[1:], -OFFSET, atol=1e-3)
    fit = start_fit(kf)
    assert fit is not None and fit.converged
    assert abs(fit.radius_m - PIPE_RADIUS_M) < 4 * fit.radius_sigma_m + 2e-6
    # the true axis passes through (x, −offset_y, −offset_z) along base x
    np.testing.assert_allclose(fit.point[1:], -OFFSET, atol=5e-5)
    assert np.degrees(np.arccos(abs(fit.direction[0]))) < 0.3
