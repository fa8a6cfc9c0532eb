"""The streaming ring front end: skipping, reflections, obstacles, per-frame diameters."""

from __future__ import annotations

import numpy as np
import pytest
from test_ring_forward_model import PIPE_RADIUS_M, cast_ring, ring_config

from pipeslam.config import PipeslamConfig
from pipeslam.errors import ConfigError
from pipeslam.frontend.ring import RingFrontend, reject_reflections
from pipeslam.types import RingFrame

N_ANGLES = 360
THETA = np.linspace(0.0, 2.0 * np.pi, N_ANGLES, endpoint=False)
SIGMA_RC_PX = 0.3
REFLECTION = slice(40, 75)  # 35° of ring seen beyond the wall
OBSTACLE = slice(200, 225)  # 25° of ring on an obstacle 6 mm proud of the wall


def _frame(
    t_ns: int,
    rng: np.random.Generator,
    *,
    radius: np.ndarray | float = PIPE_RADIUS_M,
    offset: tuple[float, float] = (0.003, -0.002),
    tilt: tuple[float, float] = (0.01, 0.02),
) -> RingFrame:
    r_c, _ = cast_ring(THETA, radius, np.array(offset), np.array(tilt))
    return RingFrame(t_ns, r_c + rng.normal(0.0, SIGMA_RC_PX, N_ANGLES), THETA.copy())


def _radius_with(*, reflection: bool, obstacle: bool) -> np.ndarray:
    radius = np.full(N_ANGLES, PIPE_RADIUS_M)
    if reflection:
        radius[REFLECTION] *= 1.4
    if obstacle:
        radius[OBSTACLE] -= 0.006
    return radius


def test_per_frame_diameters_on_straight_pipe() -> None:
    rng = np.random.default_rng(5)
    frontend = RingFrontend(ring_config())
    errors = []
    for k in range(60):
        offset = tuple(rng.uniform(-0.005, 0.005, 2))
        tilt = tuple(rng.uniform(-0.04, 0.04, 2))
        m = frontend.process(_frame(k, rng, offset=offset, tilt=tilt))
        assert m is not None and m.fit is not None
        errors.append(m.fit.diameter_m - 2 * PIPE_RADIUS_M)
        assert not m.reflection_mask.any() and not m.inward_mask.any()
    assert np.median(np.abs(errors)) < 0.3e-3
    assert frontend.counts["fits"] == 60 and frontend.counts["points_valid"] == 60 * N_ANGLES


@pytest.mark.parametrize("with_history", [False, True], ids=["first_frame", "after_clean_frames"])
def test_reflection_rejected_and_obstacle_kept_and_flagged(with_history: bool) -> None:
    rng = np.random.default_rng(8)
    frontend = RingFrontend(ring_config())
    if with_history:
        for k in range(5):
            frontend.process(_frame(k, rng))
    for k in range(3):  # a persistent reflection stays rejected
        m = frontend.process(
            _frame(10 + k, rng, radius=_radius_with(reflection=True, obstacle=True))
        )
        assert m is not None and m.fit is not None
        truth_reflection = np.zeros(N_ANGLES, dtype=bool)
        truth_reflection[REFLECTION] = True
        truth_obstacle = np.zeros(N_ANGLES, dtype=bool)
        truth_obstacle[OBSTACLE] = True
        np.testing.assert_array_equal(m.reflection_mask, truth_reflection)
        np.testing.assert_array_equal(m.inward_mask, truth_obstacle)
        assert not (m.wall_mask & (truth_reflection | truth_obstacle)).any()
        assert m.points_kept.shape[0] == N_ANGLES - truth_reflection.sum()  # obstacle kept
        assert m.residual_m[OBSTACLE].mean() == pytest.approx(-0.006, abs=0.5e-3)
        assert m.fit.diameter_m == pytest.approx(2 * PIPE_RADIUS_M, abs=0.3e-3)
    assert frontend.counts["points_reflection"] == 3 * truth_reflection.sum()
    assert frontend.counts["points_inward"] == 3 * truth_obstacle.sum()


def test_outward_seed_needs_the_history_to_agree() -> None:
    e = np.zeros(20)
    e[5:9] = [0.0022, 0.003, 0.004, 0.0035]
    e[14] = -0.003
    reflection, inward = reject_reflections(e, 0.001)
    np.testing.assert_array_equal(
        np.flatnonzero(reflection), [5, 6, 7, 8]
    )  # the segment between jumps
    np.testing.assert_array_equal(np.flatnonzero(inward), [14])
    history = np.zeros((3, 20))  # the same stretch was wall a moment ago: not a reflection
    history[:, 5:9] = e[5:9]
    history[:2, 5:9] = 0.0
    assert not reject_reflections(e, 0.001, history_residual_m=history)[0].any()


def test_stretch_across_the_seam_is_one_stretch() -> None:
    e = np.zeros(30)
    e[[28, 29, 0, 1]] = [0.0016, 0.002, 0.0012, 0.0016]
    reflection, _ = reject_reflections(e, 0.001)
    np.testing.assert_array_equal(np.flatnonzero(reflection), [0, 1, 28, 29])


def test_a_smooth_outward_bulge_is_not_a_reflection() -> None:
    # a bend or a branch opening bulges out smoothly: no jump at the stretch ends
    angle = np.linspace(-np.pi, np.pi, 360, endpoint=False)
    e = 0.008 * np.exp(-0.5 * (angle / 0.3) ** 2)
    assert not reject_reflections(e, 0.001)[0].any()
    e[150:170] += 0.01  # a reflection on top of it still is one
    np.testing.assert_array_equal(
        np.flatnonzero(reject_reflections(e, 0.001)[0]), np.arange(150, 170)
    )


def test_frames_without_laser_or_with_too_few_points_are_skipped() -> None:
    rng = np.random.default_rng(2)
    frontend = RingFrontend(ring_config())
    assert frontend.process(RingFrame(0, np.full(N_ANGLES, np.nan), THETA.copy())) is None
    ten = _frame(1, rng)
    radii = np.full(N_ANGLES, np.nan)
    keep = np.arange(0, N_ANGLES, N_ANGLES // 10)
    radii[keep] = ten.radii_px[keep]
    sparse = RingFrame(1, radii, THETA.copy())
    assert frontend.process(sparse) is None  # default minimum is 20 points
    assert frontend.counts == {
        **frontend.counts,
        "frames": 2,
        "skipped_no_laser": 1,
        "skipped_few_points": 1,
        "points_valid": 0,
    }
    lenient = RingFrontend(ring_config("frontend.ring.min_valid_points=8"))
    m = lenient.process(sparse)
    assert m is not None and m.fit is not None and m.points_ring.shape == (10, 3)
    assert m.fit.diameter_m == pytest.approx(2 * PIPE_RADIUS_M, abs=0.3e-3)


def test_radii_inside_the_cone_asymptote_are_counted_invalid() -> None:
    rng = np.random.default_rng(4)
    frontend = RingFrontend(ring_config())
    frame = _frame(0, rng)
    frame.radii_px[:7] = 0.9 * frontend.calib.r_p
    m = frontend.process(frame)
    assert m is not None and m.points_ring.shape[0] == N_ANGLES - 7
    assert frontend.counts["points_invalid"] == 7


def test_missing_calibration_is_a_config_error() -> None:
    with pytest.raises(
        ConfigError, match=r"ring\.focal_px: required to process a laser-ring stream"
    ):
        RingFrontend(PipeslamConfig())


def test_ring_order_comes_from_the_angles_not_the_array_order() -> None:
    rng = np.random.default_rng(9)
    frame = _frame(0, rng, radius=_radius_with(reflection=True, obstacle=False))
    perm = rng.permutation(N_ANGLES)
    shuffled = RingFrame(0, frame.radii_px[perm], frame.angles_rad[perm])
    m = RingFrontend(ring_config()).process(shuffled)
    assert m is not None and m.fit is not None
    truth = np.zeros(N_ANGLES, dtype=bool)
    truth[REFLECTION] = True
    np.testing.assert_array_equal(m.reflection_mask, truth[perm])
