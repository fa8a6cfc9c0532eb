"""Laser-ring triangulation: image radii to points in the ring-sensor frame.

The rig (CONTRACT.md "laser rings"): a camera (pinhole, focal length f_c px)
at the origin of the **ring** frame looking along +x, and a laser cone of
half-angle α whose apex sits on the same axis t_z behind the camera
(x = −t_z).  A wall point P lit by the cone satisfies
``√(P_y² + P_z²) = (P_x + t_z)·tan α`` and is imaged at radius
``r_c = f_c·√(P_y² + P_z²)/P_x`` and image angle θ = atan2(P_z, P_y).
Eliminating P gives, with r_p = f_c·tan α (the image radius of a point at
infinity on the cone)::

    X_c = r_p·t_z / (r_c − r_p),   R_c = r_c·X_c / f_c,
    P   = (X_c, R_c·cos θ, R_c·sin θ)                       [m, ring frame]

Only r_c > r_p lies in front of the camera; other radii are invalid.

Before r_c and θ are used the image-centre offset ``center_px`` = (c_u, c_v)
is subtracted from each ring point's image coordinates
(u, v) = (r·cos θ_raw, r·sin θ_raw).

Uncertainty: r_c carries sub-pixel noise σ_rc (px); θ is taken as exact.
First-order propagation gives a rank-1 covariance ``σ_rc²·g gᵀ`` with
``g = ∂P/∂r_c = (∂X/∂r_c, ∂R/∂r_c·cos θ, ∂R/∂r_c·sin θ)``, where
``∂X/∂r_c = −X_c/(r_c − r_p)`` and ``∂R/∂r_c = −X_c·r_p/(f_c·(r_c − r_p))``:
the point slides along its cone generator.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pipeslam.config import RingConfig
from pipeslam.errors import ConfigError, InputError

__all__ = [
    "RingCalibration",
    "centre_correct",
    "triangulate",
    "triangulate_corrected",
    "triangulate_with_covariance",
    "triangulate_with_gradient",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True, slots=True)
class RingCalibration:
    """Intrinsics of the laser-ring rig.

    ``focal_px`` f_c (px), ``cone_half_angle_rad`` α, ``baseline_m`` t_z (the
    cone apex is at x = −t_z), ``center_px`` image-centre offset (c_u, c_v) px.
    """

    focal_px: float
    cone_half_angle_rad: float
    baseline_m: float
    center_px: tuple[float, float] = (0.0, 0.0)

    @property
    def r_p(self) -> float:
        """Image radius f_c·tan α of the cone's asymptote (px)."""
        return float(self.focal_px * np.tan(self.cone_half_angle_rad))

    @classmethod
    def from_config(cls, ring: RingConfig) -> RingCalibration:
        """Calibration from the ``ring`` config section.

        Raises :class:`ConfigError` naming the first missing key.
        """
        values = {k: getattr(ring, k) for k in ("focal_px", "cone_half_angle_deg", "baseline_m")}
        for key, value in values.items():
            if value is None:
                raise ConfigError(f"ring.{key}: required to process a laser-ring stream, not set")
        return cls(
            focal_px=float(values["focal_px"]),
            cone_half_angle_rad=float(np.radians(values["cone_half_angle_deg"])),
            baseline_m=float(values["baseline_m"]),
            center_px=(float(ring.center_px[0]), float(ring.center_px[1])),
        )


def _check_frame(radii_px: ArrayLike, angles_rad: ArrayLike) -> tuple[FloatArray, FloatArray]:
    r = np.asarray(radii_px, dtype=float)
    a = np.asarray(angles_rad, dtype=float)
    if r.ndim != 1 or r.shape != a.shape:
        raise InputError(
            f"ring frame: radii_px {r.shape} and angles_rad {a.shape} must be equal 1-D shapes"
        )
    return r, a


def centre_correct(
    radii_px: ArrayLike, angles_rad: ArrayLike, center_px: tuple[float, float]
) -> tuple[FloatArray, FloatArray]:
    """Polar image coordinates about the true image centre.

    ``(u, v) = (r·cos θ − c_u, r·sin θ − c_v)``; returns ``r_c = ‖(u, v)‖``
    (px) and ``θ = atan2(v, u)`` (rad), of the radii's shape ((N,) for one
    frame, (F, N) for a stack).  NaN radii stay NaN.
    """
    r = np.asarray(radii_px, dtype=float)
    a = np.asarray(angles_rad, dtype=float)
    if r.shape != a.shape:
        raise InputError(
            f"ring frames: radii_px {r.shape} and angles_rad {a.shape} must have equal shapes"
        )
    u = r * np.cos(a) - center_px[0]
    v = r * np.sin(a) - center_px[1]
    theta = np.where(np.isfinite(r), np.arctan2(v, u), a)
    return np.hypot(u, v), theta


def triangulate_with_gradient(
    radii_px: ArrayLike, angles_rad: ArrayLike, calib: RingCalibration
) -> tuple[FloatArray, FloatArray, BoolArray, FloatArray]:
    """Triangulate radii of any shape (S,) — one frame (N,) or a stack (F, N) — with ``g = ∂P/∂r_c``.

    Returns ``points_ring`` (S, 3) m (NaN rows where invalid), ``g`` (S, 3)
    m/px (NaN where invalid; a point's covariance is ``σ_rc²·g gᵀ``),
    ``valid`` (S,) (finite radius with r_c > r_p) and the centre-corrected
    image angles θ (S,) rad.
    """
    r_c, theta = centre_correct(radii_px, angles_rad, calib.center_px)
    points, g, valid = triangulate_corrected(r_c, theta, calib)
    return points, g, valid, theta


def triangulate_corrected(
    r_c: FloatArray, theta: FloatArray, calib: RingCalibration
) -> tuple[FloatArray, FloatArray, BoolArray]:
    """:func:`triangulate_with_gradient` of radii already centre-corrected (:func:`centre_correct`).

    ``r_c`` and ``theta`` of any equal shape (S,); returns ``points_ring`` (S, 3) m,
    ``g = ∂P/∂r_c`` (S, 3) m/px (both NaN where invalid) and ``valid`` (S,).
    """
    r_p = calib.r_p
    valid = np.isfinite(r_c) & (r_c > r_p)
    denom = np.where(valid, r_c - r_p, np.nan)
    x = r_p * calib.baseline_m / denom
    rho = r_c * x / calib.focal_px
    cos_t, sin_t = np.cos(theta), np.sin(theta)
    points = np.stack([x, rho * cos_t, rho * sin_t], axis=-1)
    dx = -x / denom
    drho = -x * r_p / (calib.focal_px * denom)
    g = np.stack([dx, drho * cos_t, drho * sin_t], axis=-1)
    return points, g, valid


def triangulate_with_covariance(
    radii_px: ArrayLike,
    angles_rad: ArrayLike,
    calib: RingCalibration,
    sigma_rc_px: float,
) -> tuple[FloatArray, FloatArray, BoolArray]:
    """Triangulate one ring frame and propagate the r_c noise.

    Parameters
    ----------
    radii_px, angles_rad : array-like, shape (N,)
        Raw image radii (NaN = no laser) and their image angles, before the
        centre correction.
    calib : RingCalibration
    sigma_rc_px : float
        1-σ noise of r_c in pixels.

    Returns
    -------
    points_ring : ndarray, shape (N, 3)
        Points in the ring frame (m); NaN rows where invalid.
    point_cov : ndarray, shape (N, 3, 3)
        ``σ_rc²·g gᵀ`` (m²), NaN where invalid.
    valid : ndarray of bool, shape (N,)
        Finite radius with r_c > r_p.
    """
    _check_frame(radii_px, angles_rad)
    points, g, valid, _ = triangulate_with_gradient(radii_px, angles_rad, calib)
    cov = (sigma_rc_px**2) * g[:, :, None] * g[:, None, :]
    return points, cov, valid


def triangulate(
    radii_px: ArrayLike, angles_rad: ArrayLike, calib: RingCalibration
) -> tuple[FloatArray, BoolArray]:
    """Ring points ``(X_c, R_c·cos θ, R_c·sin θ)`` in the ring frame, shape (N, 3), and validity (N,).

    See :func:`triangulate_with_covariance` (this is it without the covariance).
    """
    points, _, valid = triangulate_with_covariance(radii_px, angles_rad, calib, 0.0)
    return points, valid
