"""An independent forward model of the laser-ring rig, used by the ring tests.

Camera pinhole at the origin looking along +x, laser cone apex at
(−t_z, 0, 0), half-angle α.  The cone generator at azimuth θ is
``A + s·u(θ)`` with ``u = (cos α, sin α cos θ, sin α sin θ)``; it meets the
cylinder ‖(P − C) × d̂‖ = R where the quadratic in s has its larger root;
the camera sees P at ``r_c = f·√(P_y² + P_z²)/P_x``, image angle θ.
"""

from __future__ import annotations

import numpy as np

from pipeslam.config import PipeslamConfig, load_config

FOCAL_PX = 800.0
ALPHA_DEG = 35.0
BASELINE_M = 0.03
PIPE_RADIUS_M = 0.059  # 118 mm pipe
ZERO2 = np.zeros(2)


def axis_direction(tilt_rad: np.ndarray) -> np.ndarray:
    d = np.array([1.0, np.tan(tilt_rad[0]), np.tan(tilt_rad[1])])
    return d / np.linalg.norm(d)


def cast_ring(
    theta: np.ndarray,
    radius_m: np.ndarray | float,
    offset_yz: np.ndarray = ZERO2,
    tilt_rad: np.ndarray = ZERO2,
    *,
    focal_px: float = FOCAL_PX,
    alpha_deg: float = ALPHA_DEG,
    baseline_m: float = BASELINE_M,
) -> tuple[np.ndarray, np.ndarray]:
    """Image radii (N,) and wall points (N, 3) of a sensor offset/tilted in a cylinder.

    ``offset_yz`` is the sensor origin minus the axis point at x = 0, so the
    axis passes through (0, −offset_y, −offset_z); ``radius_m`` may vary per ray.
    """
    alpha = np.radians(alpha_deg)
    apex = np.array([-baseline_m, 0.0, 0.0])
    c = np.array([0.0, -offset_yz[0], -offset_yz[1]])
    d = axis_direction(tilt_rad)
    u = np.stack(
        [
            np.full_like(theta, np.cos(alpha)),
            np.sin(alpha) * np.cos(theta),
            np.sin(alpha) * np.sin(theta),
        ],
        1,
    )
    q = apex - c
    q_perp = q - (q @ d) * d
    u_perp = u - np.outer(u @ d, d)
    a = (u_perp**2).sum(1)
    b = 2.0 * (u_perp @ q_perp)
    cc = q_perp @ q_perp - np.asarray(radius_m) ** 2
    s = (-b + np.sqrt(b * b - 4.0 * a * cc)) / (2.0 * a)
    P = apex + s[:, None] * u
    return focal_px * np.hypot(P[:, 1], P[:, 2]) / P[:, 0], P


def distance_to_axis(P: np.ndarray, offset_yz: np.ndarray, tilt_rad: np.ndarray) -> np.ndarray:
    q = P - np.array([0.0, -offset_yz[0], -offset_yz[1]])
    d = axis_direction(tilt_rad)
    return np.linalg.norm(q - np.outer(q @ d, d), axis=1)


def ring_config(*overrides: str, center_px: tuple[float, float] = (0.0, 0.0)) -> PipeslamConfig:
    base = {
        "ring": {
            "focal_px": FOCAL_PX,
            "cone_half_angle_deg": ALPHA_DEG,
            "baseline_m": BASELINE_M,
            "center_px": list(center_px),
        }
    }
    return load_config(base=base, overrides=overrides)


def test_forward_model_lands_on_cone_and_wall() -> None:
    theta = np.linspace(0.0, 2.0 * np.pi, 90, endpoint=False)
    off, tilt = np.array([0.004, -0.002]), np.array([0.03, -0.02])
    r_c, P = cast_ring(theta, PIPE_RADIUS_M, off, tilt)
    alpha = np.radians(ALPHA_DEG)
    on_cone = np.hypot(P[:, 1], P[:, 2]) - (P[:, 0] + BASELINE_M) * np.tan(alpha)
    np.testing.assert_allclose(on_cone, 0.0, atol=1e-12)
    np.testing.assert_allclose(distance_to_axis(P, off, tilt), PIPE_RADIUS_M, atol=1e-12)
    np.testing.assert_allclose(np.arctan2(P[:, 2], P[:, 1]) % (2 * np.pi), theta, atol=1e-12)
    assert np.all(P[:, 0] > 0) and np.all(r_c > FOCAL_PX * np.tan(alpha))
