"""Ring triangulation against the independent forward model (test_ring_forward_model)."""

from __future__ import annotations

import numpy as np
import pytest
from test_ring_forward_model import PIPE_RADIUS_M, cast_ring, distance_to_axis, ring_config

from pipeslam.config import RingConfig
from pipeslam.errors import ConfigError, InputError
from pipeslam.frontend.ring import RingCalibration, triangulate, triangulate_with_covariance

THETA = np.linspace(0.0, 2.0 * np.pi, 360, endpoint=False)


def _calib(center_px: tuple[float, float] = (0.0, 0.0)) -> RingCalibration:
    return RingCalibration.from_config(ring_config(center_px=center_px).ring)


@pytest.mark.parametrize(
    ("offset_yz", "tilt_rad"),
    [((0.0, 0.0), (0.0, 0.0)), ((0.006, -0.004), (0.05, -0.03))],
    ids=["centred", "offset_tilted"],
)
def test_noiseless_round_trip_on_the_wall(offset_yz: tuple, tilt_rad: tuple) -> None:
    off, tilt = np.array(offset_yz), np.array(tilt_rad)
    r_c, P_true = cast_ring(THETA, PIPE_RADIUS_M, off, tilt)
    points, valid = triangulate(r_c, THETA, _calib())
    assert valid.all()
    assert np.max(np.abs(distance_to_axis(points, off, tilt) - PIPE_RADIUS_M)) < 1e-4
    np.testing.assert_allclose(points, P_true, atol=1e-9)


def test_centre_offset_gives_the_same_points() -> None:
    center = (14.5, -9.25)
    off, tilt = np.array([0.003, 0.002]), np.array([-0.02, 0.01])
    r_c, P_true = cast_ring(THETA, PIPE_RADIUS_M, off, tilt)
    u = r_c * np.cos(THETA) + center[0]
    v = r_c * np.sin(THETA) + center[1]
    raw_r, raw_theta = np.hypot(u, v), np.arctan2(v, u)
    points, valid = triangulate(raw_r, raw_theta, _calib(center))
    assert valid.all()
    np.testing.assert_allclose(points, P_true, atol=1e-9)
    uncorrected, _ = triangulate(raw_r, raw_theta, _calib())
    assert np.max(np.linalg.norm(uncorrected - P_true, axis=1)) > 1e-4  # the correction matters


def test_radii_inside_the_asymptote_and_nan_are_invalid() -> None:
    calib = _calib()
    radii = np.array([np.nan, 0.5 * calib.r_p, calib.r_p, 1.5 * calib.r_p])
    points, valid = triangulate(radii, np.zeros(4), calib)
    np.testing.assert_array_equal(valid, [False, False, False, True])
    assert np.isnan(points[:3]).all() and np.isfinite(points[3]).all()


def test_covariance_is_the_propagated_rc_noise() -> None:
    calib, sigma, h = _calib(), 0.4, 1e-3
    r_c, _ = cast_ring(THETA[:12], PIPE_RADIUS_M, np.array([0.004, 0.0]))
    _, cov, _ = triangulate_with_covariance(r_c, THETA[:12], calib, sigma)
    plus, _ = triangulate(r_c + h, THETA[:12], calib)
    minus, _ = triangulate(r_c - h, THETA[:12], calib)
    g = (plus - minus) / (2 * h)
    np.testing.assert_allclose(cov, sigma**2 * g[:, :, None] * g[:, None, :], rtol=1e-6, atol=1e-18)


def test_missing_calibration_names_the_key() -> None:
    with pytest.raises(ConfigError, match=r"ring\.baseline_m: required"):
        RingCalibration.from_config(RingConfig(focal_px=800.0, cone_half_angle_deg=35.0))
    with pytest.raises(ConfigError, match=r"ring\.focal_px: required"):
        RingCalibration.from_config(RingConfig())


def test_mismatched_shapes_are_an_input_error() -> None:
    with pytest.raises(InputError, match=r"radii_px \(4,\) and angles_rad \(3,\)"):
        triangulate(np.ones(4), np.zeros(3), _calib())
