"""The batched ring front end: the same masks and walls as frame by frame, for a stack at once."""

from __future__ import annotations

import numpy as np
from test_ring_forward_model import PIPE_RADIUS_M, cast_ring, distance_to_axis, ring_config

from pipeslam.frontend.ring import RingFrontend
from pipeslam.frontend.ring_batch_fit import batch_circles, fit_walls, wall_residuals_batch
from pipeslam.frontend.ring_batch_reflections import reject_reflections_batch
from pipeslam.frontend.ring_fit import fit_ring
from pipeslam.frontend.ring_reflections import reject_reflections
from pipeslam.frontend.ring_triangulation import (
    centre_correct,
    triangulate_corrected,
    triangulate_with_covariance,
    triangulate_with_gradient,
)
from pipeslam.types import RingFrame

N_ANGLES = 360
THETA = np.linspace(0.0, 2.0 * np.pi, N_ANGLES, endpoint=False)
SIGMA_RC_PX = 0.3
REFLECTION = slice(40, 75)
OBSTACLE = slice(200, 225)


def _frame(
    t_ns, rng, *, offset=(0.003, -0.002), tilt=(0.01, 0.02), reflection=False, obstacle=False
):
    radius = np.full(N_ANGLES, PIPE_RADIUS_M)
    if reflection:
        radius[REFLECTION] *= 1.4
    if obstacle:
        radius[OBSTACLE] -= 0.006
    r_c, _ = cast_ring(THETA, radius, np.array(offset), np.array(tilt))
    return RingFrame(t_ns, r_c + rng.normal(0.0, SIGMA_RC_PX, N_ANGLES), THETA.copy())


def test_stacked_triangulation_equals_frame_by_frame_and_its_gradient_is_the_derivative() -> None:
    rng = np.random.default_rng(1)
    frontend = RingFrontend(ring_config(center_px=(1.5, -0.8)))
    frames = [_frame(k, rng) for k in range(4)]
    radii = np.stack([f.radii_px for f in frames])
    radii[2, :5] = np.nan
    points, g, valid, _ = triangulate_with_gradient(
        radii, np.broadcast_to(THETA, radii.shape), frontend.calib
    )
    for k in range(4):
        p1, cov1, v1 = triangulate_with_covariance(radii[k], THETA, frontend.calib, SIGMA_RC_PX)
        np.testing.assert_array_equal(valid[k], v1)
        np.testing.assert_allclose(points[k][v1], p1[v1], rtol=1e-12)
        np.testing.assert_allclose(
            SIGMA_RC_PX**2 * np.einsum("ni,nj->nij", g[k], g[k])[v1], cov1[v1], rtol=1e-10
        )
    # g = ∂P/∂r_c: a central difference along the corrected radius (no centre offset here)
    plain = RingFrontend(ring_config())
    h = 1e-4
    r = radii[0]
    up = triangulate_with_gradient(r + h, THETA, plain.calib)[0]
    down = triangulate_with_gradient(r - h, THETA, plain.calib)[0]
    g0 = triangulate_with_gradient(r, THETA, plain.calib)[1]
    np.testing.assert_allclose((up - down) / (2 * h), g0, rtol=1e-6)
    # the same from radii centre-corrected first (the batch path sorts them before triangulating)
    r_c, theta = centre_correct(
        radii, np.broadcast_to(THETA, radii.shape), frontend.calib.center_px
    )
    p2, g2, v2 = triangulate_corrected(r_c, theta, frontend.calib)
    np.testing.assert_array_equal(v2, valid)
    np.testing.assert_array_equal(p2[valid], points[valid])
    np.testing.assert_array_equal(g2[valid], g[valid])
    assert np.isnan(p2[~valid]).all()


def test_batch_walls_fit_the_pipe_and_flag_the_reflection_and_the_obstacle() -> None:
    rng = np.random.default_rng(8)
    frontend = RingFrontend(ring_config())
    frontend.process_batch([_frame(k, rng) for k in range(5)])  # clean history
    offsets = rng.uniform(-0.005, 0.005, (6, 2))
    tilts = rng.uniform(-0.04, 0.04, (6, 2))
    frames = [
        _frame(
            10 + k,
            rng,
            offset=tuple(offsets[k]),
            tilt=tuple(tilts[k]),
            reflection=True,
            obstacle=True,
        )
        for k in range(6)
    ]
    batch = frontend.process_batch(frames)
    assert len(batch) == 6
    np.testing.assert_allclose(batch.walls[:, 4], PIPE_RADIUS_M, atol=0.15e-3)
    truth_reflection = np.zeros(N_ANGLES, dtype=bool)
    truth_reflection[REFLECTION] = True
    truth_obstacle = np.zeros(N_ANGLES, dtype=bool)
    truth_obstacle[OBSTACLE] = True
    # the rows are in ring order; source_index takes them back to the frames' columns
    np.testing.assert_array_equal(batch.reflection, truth_reflection[batch.source_index])
    np.testing.assert_array_equal(batch.inward, truth_obstacle[batch.source_index])
    for k in range(6):  # every wall point lies on the true pipe
        wall = batch.points_ring[k][batch.wall[k]]
        assert np.abs(distance_to_axis(wall, offsets[k], tilts[k]) - PIPE_RADIUS_M).max() < 1e-3
    assert frontend.counts["points_reflection"] == 6 * truth_reflection.sum()
    assert frontend.counts["points_inward"] == 6 * truth_obstacle.sum()


def test_batch_masks_match_the_per_frame_front_end() -> None:
    rng = np.random.default_rng(3)
    frames = [_frame(k, rng, reflection=k % 3 == 0, obstacle=k % 2 == 0) for k in range(9)]
    per_frame = RingFrontend(ring_config())
    batched = RingFrontend(ring_config())
    batch = batched.process_batch(frames)
    for k, frame in enumerate(frames):
        m = per_frame.process(frame)
        assert m is not None
        back = np.argsort(batch.source_index[k])
        np.testing.assert_array_equal(batch.reflection[k][back], m.reflection_mask)
        np.testing.assert_array_equal(batch.inward[k][back], m.inward_mask)


def test_frames_without_laser_or_with_few_points_are_skipped_in_a_batch() -> None:
    rng = np.random.default_rng(2)
    frontend = RingFrontend(ring_config())
    sparse = _frame(1, rng).radii_px.copy()
    sparse[np.arange(N_ANGLES) % 36 != 0] = np.nan  # 10 points, fewer than the default 20
    frames = [
        RingFrame(0, np.full(N_ANGLES, np.nan), THETA.copy()),
        RingFrame(1, sparse, THETA.copy()),
        _frame(2, rng),
    ]
    batch = frontend.process_batch(frames)
    np.testing.assert_array_equal(batch.t_ns, [2])
    assert frontend.counts["skipped_no_laser"] == 1 and frontend.counts["skipped_few_points"] == 1
    empty = frontend.process_batch(frames[:2])
    assert len(empty) == 0 and empty.walls.shape == (0, 5)


def test_batched_reflections_skip_invalid_points_and_wrap_the_seam() -> None:
    e = np.zeros((2, 30))
    e[0, [28, 29, 0, 1]] = [0.0016, 0.002, 0.0012, 0.0016]  # across the seam
    e[1, 5:9] = [0.0022, 0.003, 0.004, 0.0035]
    e[1, 14] = -0.003
    n_valid = np.array([30, 20])  # row 1: only its first 20 entries are points
    e[1, 20:] = 0.01  # padding: must be ignored
    reflection, inward = reject_reflections_batch(e, np.array([0.001, 0.001]), n_valid)
    for k in range(2):
        n = n_valid[k]
        ref1, inw1 = reject_reflections(e[k, :n], 0.001)
        np.testing.assert_array_equal(reflection[k, :n], ref1)
        np.testing.assert_array_equal(inward[k, :n], inw1)
        assert not reflection[k, n:].any() and not inward[k, n:].any()
    np.testing.assert_array_equal(np.flatnonzero(reflection[0]), [0, 1, 28, 29])
    history = np.full((2, 30), np.inf)
    history[1, 5:9] = 0.0  # the same stretch was wall a moment ago: not a reflection
    assert not reject_reflections_batch(e, np.array([0.001, 0.001]), n_valid, history)[0][1].any()


def test_batch_circles_and_walls_recover_noisy_rings_among_outliers() -> None:
    rng = np.random.default_rng(6)
    F = 5
    offsets = rng.uniform(-0.006, 0.006, (F, 2))
    tilts = rng.uniform(-0.03, 0.03, (F, 2))
    points = np.stack([cast_ring(THETA, PIPE_RADIUS_M, offsets[k], tilts[k])[1] for k in range(F)])
    points += rng.normal(0.0, 20e-6, points.shape)
    points[:, 100:130, 1:] *= (
        1.3  # a third of the wall is beyond the wall... in a tenth of the ring
    )
    valid = np.ones((F, N_ANGLES), dtype=bool)
    valid[:, 300:] = False  # and a stretch without laser
    safe = np.where(valid[..., None], points, 0.0)
    centre, radius, inliers = batch_circles(safe[..., 1:], valid, np.full(F, 1e-3), 32, rng)
    assert not inliers[:, 100:130].any() and not inliers[:, 300:].any()
    assert inliers[:, :100].all()
    p0 = np.column_stack([centre, np.zeros((F, 2)), radius])
    p = fit_walls(p0, safe, inliers.astype(float), np.zeros(2), np.radians(5.0), 6)
    for k in range(F):  # the same minimum as the per-frame Levenberg–Marquardt fit
        one = fit_ring(points[k][inliers[k]])
        np.testing.assert_allclose(p[k, 4], 0.5 * one.diameter_m, atol=1e-9)
        np.testing.assert_allclose(
            p[k, 2:4], one.tilt_rad, atol=2e-5
        )  # fit_ring mixes in its mirror mode
        assert (
            abs(p[k, 4] - PIPE_RADIUS_M) < 4.0 * 0.5 * one.sigma[4]
        )  # and within its noise of the truth
    np.testing.assert_allclose(-p[:, :2], offsets, atol=1e-4)
    e = wall_residuals_batch(p, safe)
    assert np.abs(e[inliers]).max() < 1e-4
    assert e[:, 100:130].min() > 0.01
