"""Per-frame pipe fit of one laser ring: sensor offset, tilt and diameter.

The wall points Pᵢ of one ring (ring frame, m) lie on the pipe's cylinder.
The pipe axis crosses the ring frame's x = 0 plane at A = (0, a_y, a_z) with
direction d ∝ (1, tan τ_y, tan τ_z) (τ_y turns the axis towards +y, τ_z
towards +z), and the radius is R.  The geometric residual of a point is its
distance to the axis minus R (positive outward)::

    eᵢ = ‖(Pᵢ − A) − ((Pᵢ − A)·d̂) d̂‖ − R

Five parameters p = (a_y, a_z, τ_y, τ_z, R) are found by Levenberg–Marquardt
on Σ eᵢ²/s² + ‖(τ − τ̄)/σ_τ‖² (a Gaussian prior on the tilt, τ̄ from the
caller, e.g. the mounting of the sensor).
Because the ring lies on a cone, not in a plane, its points spread along x
with the offset and the tilt, which makes the tilt observable from one ring;
near a centred, untilted sensor that information vanishes and the prior
dominates.  The covariance is ``(JᵀJ/s² + Λ_τ)⁻¹`` at the solution with
``s² = Σ eᵢ²/(n − 5)``; it is reported for q = (offset_y, offset_z, τ_y,
τ_z, D) with offset = −(a_y, a_z) (the sensor origin relative to the axis,
measured in the ring frame's y, z at x = 0) and D = 2R.  The geometric
residual is an exact point-to-surface distance, so R carries no algebraic
bias; the mirror solution (τ → −τ) is tried as a second start.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pipeslam.errors import EstimationError

__all__ = ["RingFit", "fit_ring", "radial_residuals", "robust_circle"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

_MIN_POINTS = 6
_MAX_DAMPING_TRIES = 6
_S2_FLOOR = 1e-18  # (1 nm)²: keeps a noiseless ring's normal equations finite
_TO_OUTPUT = np.diag([-1.0, -1.0, 1.0, 1.0, 2.0])


@dataclass(frozen=True, slots=True)
class RingFit:
    """The pipe as seen by one ring, in the ring frame.

    ``offset_yz`` (2,) m: the sensor origin minus the axis crossing of x = 0
    (so ``−offset_yz`` is where the axis passes); ``tilt_rad`` (2,) (τ_y, τ_z)
    of the axis direction ∝ (1, tan τ_y, tan τ_z); ``diameter_m`` 2R;
    ``covariance`` (5, 5) of (offset_y, offset_z, τ_y, τ_z, D) in m, rad, m;
    ``rmse_m`` = √(Σe²/(n − 5)); ``n_points`` used; ``ring_x_m`` mean x of them.
    """

    offset_yz: FloatArray
    tilt_rad: FloatArray
    diameter_m: float
    covariance: FloatArray
    rmse_m: float
    n_points: int
    ring_x_m: float

    @property
    def sigma(self) -> FloatArray:
        """1-σ of (offset_y, offset_z, τ_y, τ_z, D)."""
        return np.sqrt(np.diag(self.covariance))

    @property
    def axis_direction(self) -> FloatArray:
        """Unit axis direction (3,) in the ring frame."""
        d = np.array([1.0, np.tan(self.tilt_rad[0]), np.tan(self.tilt_rad[1])])
        return d / np.linalg.norm(d)


def _params(fit: RingFit) -> FloatArray:
    return np.array([-fit.offset_yz[0], -fit.offset_yz[1], *fit.tilt_rad, 0.5 * fit.diameter_m])


def _residuals_jacobian(p: FloatArray, points: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Residuals e (N,) and ∂e/∂p (N, 5) with ∂e/∂A = −n, ∂e/∂d̂ = −(q·d̂)n, ∂e/∂R = −1."""
    tan_y, tan_z = np.tan(p[2]), np.tan(p[3])
    d = np.array([1.0, tan_y, tan_z])
    norm_d = float(np.linalg.norm(d))
    d_hat = d / norm_d
    q = points - np.array([0.0, p[0], p[1]])
    s = q @ d_hat
    w = q - s[:, None] * d_hat
    dist = np.linalg.norm(w, axis=1)
    n = w / dist[:, None]
    J = np.empty((points.shape[0], 5))
    J[:, 0] = -n[:, 1]
    J[:, 1] = -n[:, 2]
    J[:, 2] = -s * n[:, 1] * (1.0 + tan_y**2) / norm_d
    J[:, 3] = -s * n[:, 2] * (1.0 + tan_z**2) / norm_d
    J[:, 4] = -1.0
    return dist - p[4], J


def _residuals(p: FloatArray, points: FloatArray) -> FloatArray:
    """Residuals e (N,): distance from the axis (A, d̂) minus R."""
    d = np.array([1.0, np.tan(p[2]), np.tan(p[3])])
    d_hat = d / np.linalg.norm(d)
    q = points - np.array([0.0, p[0], p[1]])
    w = q - (q @ d_hat)[:, None] * d_hat
    return np.linalg.norm(w, axis=1) - p[4]


def radial_residuals(fit: RingFit, points_ring: ArrayLike) -> FloatArray:
    """Signed distance (N,) of points (N, 3) in the ring frame from the fitted wall, + outward (m)."""
    return _residuals(_params(fit), np.asarray(points_ring, dtype=float))


def robust_circle(
    yz: ArrayLike, band_m: float, n_hypotheses: int = 64, seed: int = 0
) -> tuple[FloatArray, float, BoolArray]:
    """RANSAC circle through 2-D points (N, 2): centre (2,), radius, inliers (N,).

    Circles through ``n_hypotheses`` seeded random triplets are scored by the
    number of points within ``band_m`` of them; the best one's inliers are
    refitted algebraically (Kåsa: y² + z² = 2c_y y + 2c_z z + k).
    """
    yz = np.asarray(yz, dtype=float)
    n = yz.shape[0]
    if n < 3:
        raise EstimationError(f"ring fit: need at least 3 points for a circle, got {n}")
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, n, size=(n_hypotheses, 3))  # repeated indices give det = 0: skipped
    a, b, c = yz[idx[:, 0]], yz[idx[:, 1]], yz[idx[:, 2]]
    sa, sb, sc = (a * a).sum(1), (b * b).sum(1), (c * c).sum(1)
    det = 2.0 * (
        a[:, 0] * (b[:, 1] - c[:, 1])
        + b[:, 0] * (c[:, 1] - a[:, 1])
        + c[:, 0] * (a[:, 1] - b[:, 1])
    )
    ok = np.abs(det) > 1e-12
    det = np.where(ok, det, 1.0)
    cy = (sa * (b[:, 1] - c[:, 1]) + sb * (c[:, 1] - a[:, 1]) + sc * (a[:, 1] - b[:, 1])) / det
    cz = (sa * (c[:, 0] - b[:, 0]) + sb * (a[:, 0] - c[:, 0]) + sc * (b[:, 0] - a[:, 0])) / det
    centres = np.stack([cy, cz], axis=1)
    radii = np.linalg.norm(a - centres, axis=1)
    dev = np.abs(np.linalg.norm(yz[None, :, :] - centres[:, None, :], axis=2) - radii[:, None])
    score = np.where(ok, (dev < band_m).sum(axis=1), -1)
    inliers = dev[int(np.argmax(score))] < band_m
    if inliers.sum() < 3:
        raise EstimationError("ring fit: no circle found among the ring points")
    centre, radius = _kasa_circle(yz[inliers])
    return centre, radius, inliers


def _kasa_circle(yz: FloatArray) -> tuple[FloatArray, float]:
    """Algebraic circle fit y² + z² = 2c_y y + 2c_z z + k → centre (2,), radius."""
    A = np.column_stack([2.0 * yz, np.ones(yz.shape[0])])
    sol, *_ = np.linalg.lstsq(A, (yz**2).sum(1), rcond=None)
    centre = sol[:2]
    return centre, float(np.sqrt(max(sol[2] + centre @ centre, 0.0)))


def _solve(
    p: FloatArray,
    points: FloatArray,
    s2: float,
    prior: tuple[FloatArray, FloatArray],
    max_iterations: int,
) -> tuple[FloatArray, float]:
    """Levenberg–Marquardt on Σe²/s² + Σ info·(p − mean)²; returns p and its cost."""
    mean, info = prior

    def total(q: FloatArray) -> float:
        e = _residuals(q, points)
        return float((e @ e) / s2 + (info * (q - mean) ** 2).sum())

    cost, lam = total(p), 1e-3
    for _ in range(max_iterations):
        e, J = _residuals_jacobian(p, points)
        H = J.T @ J / s2 + np.diag(info)
        g = J.T @ e / s2 + info * (p - mean)
        for _ in range(_MAX_DAMPING_TRIES):
            step = -np.linalg.solve(H + lam * np.diag(np.diag(H) + 1e-12), g)
            new_cost = total(p + step)
            if np.isfinite(new_cost) and new_cost <= cost:
                break
            lam *= 10.0
        else:
            break  # no descent left: at the minimum to rounding
        p, decrease, cost = p + step, cost - new_cost, new_cost
        lam = max(lam / 10.0, 1e-9)
        if decrease <= 1e-10 * max(cost, 1.0):
            break
    return p, cost


def fit_ring(
    points_ring: ArrayLike,
    *,
    tilt_prior_rad: ArrayLike = (0.0, 0.0),
    tilt_prior_sigma_rad: float = np.radians(5.0),
    init: RingFit | None = None,
    multistart: bool = True,
    max_iterations: int = 30,
) -> RingFit:
    """Fit the pipe cylinder to one ring's wall points (module docstring has the maths).

    Parameters
    ----------
    points_ring : array-like, shape (N, 3)
        Wall points in the ring frame (m), N ≥ 6.
    tilt_prior_rad : array-like, shape (2,)
        Prior mean τ̄ of (τ_y, τ_z), e.g. the pipe axis ≈ the base x axis seen
        through the sensor's mounting.
    tilt_prior_sigma_rad : float
        Prior 1-σ of each tilt angle (> 0).
    init : RingFit, optional
        Start (e.g. the previous frame's fit); otherwise an algebraic circle.
    multistart : bool
        Also start from the mirrored tilt of the first solution (the two
        local minima of a near-centred ring) and keep the cheaper one.
    max_iterations : int

    Raises
    ------
    EstimationError
        Too few points or no finite solution.
    """
    points = np.asarray(points_ring, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3:
        raise EstimationError(f"ring fit: points must have shape (N, 3), got {points.shape}")
    n = points.shape[0]
    if n < _MIN_POINTS:
        raise EstimationError(f"ring fit: need at least {_MIN_POINTS} points, got {n}")
    mean = np.zeros(5)
    mean[2:4] = np.asarray(tilt_prior_rad, dtype=float)
    info = np.zeros(5)
    info[2:4] = 1.0 / tilt_prior_sigma_rad**2
    x_bar = float(points[:, 0].mean())
    if init is None:
        centre, radius = _kasa_circle(points[:, 1:])
        p0 = np.array([*(centre - x_bar * np.tan(mean[2:4])), *mean[2:4], radius])
    else:
        p0 = _params(init)
    prior = (mean, info)
    e0 = _residuals(p0, points)
    p, _ = _solve(p0, points, max(float(e0 @ e0) / n, _S2_FLOOR), prior, max_iterations)
    e = _residuals(p, points)
    s2 = max(float(e @ e) / max(n - 5, 1), _S2_FLOOR)
    p, cost = _solve(p, points, s2, prior, max_iterations)
    if multistart:
        q, cost_q = _solve(_mirror(p, x_bar, mean[2:4]), points, s2, prior, max_iterations)
        if cost_q < cost:
            p = q
    if not np.all(np.isfinite(p)):
        raise EstimationError(f"ring fit: no finite solution from {n} points")
    e, J = _residuals_jacobian(p, points)
    rms2 = float(e @ e) / (n - 5)
    cov_p = np.linalg.inv(J.T @ J / max(rms2, _S2_FLOOR) + np.diag(info))
    cov = _TO_OUTPUT @ cov_p @ _TO_OUTPUT.T
    return RingFit(
        offset_yz=-p[:2].copy(),
        tilt_rad=p[2:4].copy(),
        diameter_m=float(2.0 * p[4]),
        covariance=0.5 * (cov + cov.T),
        rmse_m=float(np.sqrt(rms2)),
        n_points=n,
        ring_x_m=x_bar,
    )


def _mirror(p: FloatArray, x_bar: float, tilt_mean: FloatArray) -> FloatArray:
    """The start with the tilt reflected about its prior mean, axis kept where the ring is (x = x̄)."""
    q = p.copy()
    q[2:4] = 2.0 * tilt_mean - p[2:4]
    q[:2] = p[:2] + x_bar * (np.tan(p[2:4]) - np.tan(q[2:4]))
    return q
