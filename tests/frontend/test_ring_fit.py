"""The per-frame cylinder fit: exact on noiseless rings, unbiased and honest with noise."""

from __future__ import annotations

import numpy as np
import pytest
from test_ring_forward_model import PIPE_RADIUS_M, cast_ring, ring_config

from pipeslam.errors import EstimationError
from pipeslam.frontend.ring import RingCalibration, fit_ring, triangulate
from pipeslam.frontend.ring_circle import robust_circle
from pipeslam.frontend.ring_fit import radial_residuals

THETA = np.linspace(0.0, 2.0 * np.pi, 360, endpoint=False)
CALIB = RingCalibration.from_config(ring_config().ring)
SIGMA_RC_PX = 0.3


def test_noiseless_fit_recovers_offset_tilt_and_diameter() -> None:
    off, tilt = np.array([0.005, -0.003]), np.array([0.04, 0.025])
    r_c, _ = cast_ring(THETA, PIPE_RADIUS_M, off, tilt)
    points, _ = triangulate(r_c, THETA, CALIB)
    fit = fit_ring(points)
    np.testing.assert_allclose(fit.offset_yz, off, atol=1e-7)
    np.testing.assert_allclose(fit.tilt_rad, tilt, atol=1e-5)
    assert fit.diameter_m == pytest.approx(2 * PIPE_RADIUS_M, abs=1e-8)
    assert fit.rmse_m < 1e-8 and fit.n_points == THETA.size
    np.testing.assert_allclose(radial_residuals(fit, points), 0.0, atol=1e-8)


def test_noisy_fits_are_unbiased_and_their_covariance_is_honest() -> None:
    rng = np.random.default_rng(20261212)
    n_frames = 200
    errors, z = np.empty((n_frames, 5)), np.empty((n_frames, 5))
    for k in range(n_frames):
        off = rng.uniform(-0.006, 0.006, 2)
        tilt = rng.uniform(-np.radians(3.0), np.radians(3.0), 2)
        r_c, _ = cast_ring(THETA, PIPE_RADIUS_M, off, tilt)
        points, valid = triangulate(r_c + rng.normal(0.0, SIGMA_RC_PX, THETA.size), THETA, CALIB)
        fit = fit_ring(points[valid])
        truth = np.array([*off, *tilt, 2 * PIPE_RADIUS_M])
        errors[k] = np.array([*fit.offset_yz, *fit.tilt_rad, fit.diameter_m]) - truth
        z[k] = errors[k] / fit.sigma
    assert np.median(np.abs(errors[:, 4])) < 0.3e-3
    # unbiased: the mean diameter error is within 3 standard errors of zero
    assert abs(errors[:, 4].mean()) < 3 * errors[:, 4].std() / np.sqrt(n_frames)
    within = (np.abs(z) < 3.0).mean(axis=0)
    assert np.all(within >= 0.95), within
    # not over-cautious either: the diameter's normalised errors have about unit spread
    assert 0.7 < np.std(z[:, 4]) < 1.3


def test_a_centred_ring_reports_its_tilt_as_weakly_determined() -> None:
    rng = np.random.default_rng(3)

    def tilt_sigma(off: np.ndarray) -> tuple[float, float]:
        r_c, _ = cast_ring(THETA, PIPE_RADIUS_M, off)
        points, _ = triangulate(r_c + rng.normal(0.0, SIGMA_RC_PX, THETA.size), THETA, CALIB)
        fit = fit_ring(points)
        return float(fit.sigma[2:4].min()), fit.diameter_m

    centred, d_centred = tilt_sigma(np.zeros(2))
    offset, d_offset = tilt_sigma(np.array([0.005, 0.0]))
    assert centred > 3.0 * offset  # a centred, untilted ring hardly sees its tilt
    assert d_centred == pytest.approx(2 * PIPE_RADIUS_M, abs=0.1e-3)
    assert d_offset == pytest.approx(2 * PIPE_RADIUS_M, abs=0.1e-3)


def test_robust_circle_ignores_a_third_of_outliers() -> None:
    rng = np.random.default_rng(7)
    yz = np.column_stack([np.cos(THETA), np.sin(THETA)]) * 0.059 + np.array([0.002, -0.001])
    yz[:120] *= rng.uniform(1.2, 1.6, (120, 1))
    centre, radius, inliers = robust_circle(yz, band_m=1e-4)
    np.testing.assert_allclose(centre, [0.002, -0.001], atol=1e-9)
    assert radius == pytest.approx(0.059, abs=1e-9)
    assert not inliers[:120].any() and inliers[120:].all()


def test_too_few_points_is_an_estimation_error() -> None:
    with pytest.raises(EstimationError, match=r"need at least 7 points, got 4"):
        fit_ring(np.ones((4, 3)))
    with pytest.raises(EstimationError, match=r"shape \(N, 3\), got \(5, 2\)"):
        fit_ring(np.ones((5, 2)))
    with pytest.raises(EstimationError, match=r"ring fit: .* from 10 points"):
        fit_ring(np.ones((10, 3)))  # all on the axis: no wall to fit


@pytest.mark.parametrize("ovality_cs", [(0.0, 0.0), (0.001, -0.0007)], ids=["circular", "oval"])
def test_residual_jacobian_matches_central_differences(ovality_cs: tuple[float, float]) -> None:
    from pipeslam.frontend.ring_wall import wall_residuals, wall_residuals_jacobian

    rng = np.random.default_rng(11)
    points = rng.normal(0.0, 0.05, (40, 3)) + np.array([0.05, 0.0, 0.0])
    p = np.array([0.004, -0.002, 0.07, -0.05, 0.06, *ovality_cs])
    _, J = wall_residuals_jacobian(p, points)
    h = 1e-7
    numeric = np.stack(
        [
            (wall_residuals(p + h * e, points) - wall_residuals(p - h * e, points)) / (2 * h)
            for e in np.eye(7)
        ],
        axis=1,
    )
    np.testing.assert_allclose(J, numeric, rtol=1e-6, atol=1e-8)


def _oval_ring(ovality: float, off: np.ndarray, tilt: np.ndarray, rng: np.random.Generator):
    # r(φ) = R·(1 + ovality/2·cos 2(φ − φ_major)), φ taken as the image angle (the sensor is near the axis)
    radius = PIPE_RADIUS_M * (1.0 + 0.5 * ovality * np.cos(2.0 * (THETA - 0.4)))
    r_c, _ = cast_ring(THETA, radius, off, tilt)
    points, _ = triangulate(r_c + rng.normal(0.0, SIGMA_RC_PX, THETA.size), THETA, CALIB)
    return points


def test_ovality_is_recovered_when_the_tilt_is_known() -> None:
    rng = np.random.default_rng(13)
    off, tilt = np.array([0.002, -0.001]), np.array([0.01, -0.02])
    points = _oval_ring(0.02, off, tilt, rng)
    fit = fit_ring(points, fit_ovality=True, tilt_prior_rad=tilt, tilt_prior_sigma_rad=1e-3)
    assert fit.diameter_m == pytest.approx(2 * PIPE_RADIUS_M, abs=0.1e-3)
    assert fit.ovality == pytest.approx(0.02, abs=0.002)
    assert np.degrees(0.5 * np.arctan2(fit.ovality_cs_m[1], fit.ovality_cs_m[0])) == pytest.approx(
        np.degrees(0.4), abs=3.0
    )


def test_the_circular_fit_of_an_oval_pipe_is_biased_low_as_documented() -> None:
    rng = np.random.default_rng(14)
    ovality = 0.02
    points = _oval_ring(ovality, np.array([0.003, -0.002]), np.array([0.01, 0.02]), rng)
    fit = fit_ring(points)
    bias = fit.diameter_m - 2 * PIPE_RADIUS_M
    assert -2 * PIPE_RADIUS_M * ovality / 2 * 1.2 < bias < -0.1e-3


def test_a_centred_untilted_sensor_is_honest_too() -> None:
    # the two tilt modes of a centred ring are equally good: their spread is in the covariance
    rng = np.random.default_rng(21)
    r_c, _ = cast_ring(THETA, PIPE_RADIUS_M)
    z = []
    for _ in range(60):
        points, _ = triangulate(r_c + rng.normal(0.0, SIGMA_RC_PX, THETA.size), THETA, CALIB)
        fit = fit_ring(points)
        z.append(np.abs(np.array([*fit.offset_yz, *fit.tilt_rad]) / fit.sigma[:4]))
    assert np.all((np.array(z) < 3.0).mean(axis=0) >= 0.95)
