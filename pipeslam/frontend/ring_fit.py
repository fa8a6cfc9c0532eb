"""Per-frame pipe fit of one laser ring: sensor offset, tilt, diameter and ovality.

The wall points Pᵢ of one ring (ring frame, m) lie on the pipe wall.  The
pipe axis crosses the ring frame's x = 0 plane at A = (0, a_y, a_z) with
direction d ∝ (1, tan τ_y, tan τ_z) (τ_y turns the axis towards +y, τ_z
towards +z).  With wᵢ = qᵢ − (qᵢ·d̂)d̂, qᵢ = Pᵢ − A, the point's perpendicular
from the axis and φᵢ = atan2(w_z, w_y) its angle about the axis, the wall is
an elliptic cylinder to first order in its ovality::

    r(φ) = R + c·cos 2φ + s·sin 2φ,      eᵢ = ‖wᵢ‖ − r(φᵢ)   (+ outward)

(``fit_ovality=False``, the default, fixes c = s = 0: the circular
cylinder).  The parameters p = (a_y, a_z, τ_y, τ_z, R, c, s) minimise
Σ eᵢ²/s² + ‖(τ − τ̄)/σ_τ‖² (a Gaussian prior on the tilt, τ̄ from the caller,
e.g. the sensor's mounting) by Levenberg–Marquardt with the exact Jacobian.

What one ring can tell: the ring lies on a cone, so with the sensor off the
axis its points spread along x (X − X̄ ∝ −offset·cos(θ − θ_off)/tan α).  A
tilt error δ then moves the residuals by ∝ δ·offset·cos θ·cos(θ − θ_δ)/tan α:
a constant plus a cos 2θ term.  With a circular wall the cos 2θ term pins δ,
which makes the tilt observable from one ring (well off-centre, weakly near
the centre, where the prior dominates) and leaves R unbiased.  On an oval
pipe the same term is the ovality: the circular fit then explains the
ellipse by a wrong tilt, and D is biased low, by up to about D·ovality/2.
With ``fit_ovality=True`` the cos 2θ term belongs to (c, s), the tilt is left
to its prior, and R moves with the tilt error (first order in δ·offset):
use it when the tilt is known (a tight prior from the trajectory).

Covariance: ``(JᵀJ/s² + Λ_τ)⁻¹`` at the solution, ``s² = Σ eᵢ²/(n − k)``
(k = 7 or 5 parameters), reported for q = (offset_y, offset_z, τ_y, τ_z, D)
with offset = −(a_y, a_z) (the sensor origin relative to the axis, in the
ring frame's y, z at x = 0) and D = 2R.  eᵢ is a geometric point-to-surface
distance, so R carries no algebraic bias.  The mirrored tilt (τ → 2τ̄ − τ,
axis kept at the ring's mean x) is tried as a second start.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pipeslam.errors import EstimationError
from pipeslam.frontend.ring_circle import kasa_circle
from pipeslam.frontend.ring_wall import wall_residuals, wall_residuals_jacobian

__all__ = ["RingFit", "fit_ring", "radial_residuals"]

FloatArray = NDArray[np.float64]

_MIN_POINTS = 6
_MAX_DAMPING_TRIES = 6
_COST_TOL = 1e-7  # relative χ² decrease at which LM stops (χ² ≈ n, so far below 1)
_S2_FLOOR = 1e-18  # (1 nm)²: keeps a noiseless ring's normal equations finite
_TO_OUTPUT = np.diag([-1.0, -1.0, 1.0, 1.0, 2.0, 1.0, 1.0])


@dataclass(frozen=True, slots=True)
class RingFit:
    """The pipe as seen by one ring, in the ring frame.

    ``offset_yz`` (2,) m: the sensor origin minus the axis crossing of x = 0
    (so ``−offset_yz`` is where the axis passes); ``tilt_rad`` (2,) (τ_y, τ_z)
    of the axis direction ∝ (1, tan τ_y, tan τ_z); ``diameter_m`` 2R, the mean
    diameter of the section; ``covariance`` (5, 5) of (offset_y, offset_z,
    τ_y, τ_z, D) in m, rad, m; ``ovality_cs_m`` (2,) the harmonic (c, s) of
    r(φ) (zeros when not fitted); ``covariance_full`` (7, 7) with (c, s)
    appended; ``rmse_m`` = √(Σe²/(n − k)); ``n_points`` used; ``ring_x_m``
    their mean x.
    """

    offset_yz: FloatArray
    tilt_rad: FloatArray
    diameter_m: float
    covariance: FloatArray
    rmse_m: float
    n_points: int
    ring_x_m: float
    ovality_cs_m: FloatArray
    covariance_full: FloatArray

    @property
    def sigma(self) -> FloatArray:
        """1-σ of (offset_y, offset_z, τ_y, τ_z, D)."""
        return np.sqrt(np.diag(self.covariance))

    @property
    def ovality(self) -> float:
        """(D_max − D_min)/D_mean = 4·√(c² + s²)/D."""
        return float(4.0 * np.hypot(*self.ovality_cs_m) / self.diameter_m)

    @property
    def axis_direction(self) -> FloatArray:
        """Unit axis direction (3,) in the ring frame."""
        d = np.array([1.0, np.tan(self.tilt_rad[0]), np.tan(self.tilt_rad[1])])
        return d / np.linalg.norm(d)


def _params(fit: RingFit) -> FloatArray:
    return np.array(
        [
            -fit.offset_yz[0],
            -fit.offset_yz[1],
            *fit.tilt_rad,
            0.5 * fit.diameter_m,
            *fit.ovality_cs_m,
        ]
    )


def radial_residuals(fit: RingFit, points_ring: ArrayLike) -> FloatArray:
    """Signed distance (N,) of points (N, 3) in the ring frame from the fitted wall, + outward (m)."""
    return wall_residuals(_params(fit), np.asarray(points_ring, dtype=float))


def _solve(
    p: FloatArray,
    points: FloatArray,
    s2: float,
    prior: tuple[FloatArray, FloatArray],
    active: NDArray[np.bool_],
    max_iterations: int,
) -> tuple[FloatArray, float]:
    """Levenberg–Marquardt on Σe²/s² + Σ info·(p − mean)² over the ``active`` parameters."""
    mean, info = prior[0][active], prior[1][active]

    def total(q: FloatArray) -> float:
        e = wall_residuals(q, points)
        return float((e @ e) / s2 + (info * (q[active] - mean) ** 2).sum())

    cost, lam = total(p), 1e-3
    for _ in range(max_iterations):
        e, J = wall_residuals_jacobian(p, points)
        J = J[:, active]
        H = J.T @ J / s2 + np.diag(info)
        g = J.T @ e / s2 + info * (p[active] - mean)
        new = p.copy()
        for _ in range(_MAX_DAMPING_TRIES):
            new[active] = p[active] - np.linalg.solve(H + lam * np.diag(np.diag(H) + 1e-12), g)
            new_cost = total(new)
            if np.isfinite(new_cost) and new_cost <= cost:
                break
            lam *= 10.0
        else:
            break  # no descent left: at the minimum to rounding
        p, decrease, cost = new, cost - new_cost, new_cost
        lam = max(lam / 10.0, 1e-9)
        if decrease <= _COST_TOL * max(cost, 1.0):
            break
    return p, cost


def fit_ring(
    points_ring: ArrayLike,
    *,
    tilt_prior_rad: ArrayLike = (0.0, 0.0),
    tilt_prior_sigma_rad: float = np.radians(5.0),
    init: RingFit | None = None,
    fit_ovality: bool = False,
    multistart: bool = True,
    max_iterations: int = 30,
) -> RingFit:
    """Fit the pipe wall to one ring's wall points (module docstring has the maths).

    Parameters
    ----------
    points_ring : array-like, shape (N, 3)
        Wall points in the ring frame (m); N ≥ 6, and N ≥ 9 with ovality.
    tilt_prior_rad : array-like, shape (2,)
        Prior mean τ̄ of (τ_y, τ_z), e.g. the pipe axis ≈ the base x axis seen
        through the sensor's mounting.
    tilt_prior_sigma_rad : float
        Prior 1-σ of each tilt angle (> 0).
    init : RingFit, optional
        Start (e.g. the previous frame's fit); otherwise an algebraic circle.
    fit_ovality : bool
        Fit the cos 2φ / sin 2φ harmonic of the radius (else c = s = 0);
        needs a tight tilt prior (module docstring).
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
    k = 7 if fit_ovality else 5
    if n < max(_MIN_POINTS, k + 2):
        raise EstimationError(f"ring fit: need at least {max(_MIN_POINTS, k + 2)} points, got {n}")
    active = np.arange(7) < k
    mean, info = np.zeros(7), np.zeros(7)
    mean[2:4] = np.asarray(tilt_prior_rad, dtype=float)
    info[2:4] = 1.0 / tilt_prior_sigma_rad**2
    x_bar = float(points[:, 0].mean())
    if init is None:
        centre, radius = kasa_circle(points[:, 1:])
        p0 = np.array([*(centre - x_bar * np.tan(mean[2:4])), *mean[2:4], radius, 0.0, 0.0])
    else:
        p0 = _params(init)
        p0[~active] = 0.0
    prior = (mean, info)
    try:
        modes = _modes(p0, points, prior, active, n - k, max_iterations, multistart, x_bar)
        if not all(np.isfinite(c) and np.all(np.isfinite(m)) for c, m in modes):
            raise EstimationError(f"ring fit: no finite solution from {n} points")
        p, cov_p, rms2 = _mixture(modes, points, prior, active, n - k)
    except np.linalg.LinAlgError as err:
        raise EstimationError(f"ring fit: singular normal equations from {n} points") from err
    cov = _TO_OUTPUT @ cov_p @ _TO_OUTPUT.T
    cov = 0.5 * (cov + cov.T)
    return RingFit(
        offset_yz=-p[:2].copy(),
        tilt_rad=p[2:4].copy(),
        diameter_m=float(2.0 * p[4]),
        covariance=cov[:5, :5].copy(),
        rmse_m=float(np.sqrt(rms2)),
        n_points=n,
        ring_x_m=x_bar,
        ovality_cs_m=p[5:7].copy(),
        covariance_full=cov,
    )


def _modes(
    p0: FloatArray,
    points: FloatArray,
    prior: tuple[FloatArray, FloatArray],
    active: NDArray[np.bool_],
    dof: int,
    max_iterations: int,
    multistart: bool,
    x_bar: float,
) -> list[tuple[float, FloatArray]]:
    """Local minima (χ² cost, p): from ``p0`` (solved with s² from its residuals, then again
    with s² from the solution's), and from its mirrored tilt when ``multistart``."""
    e0 = wall_residuals(p0, points)
    n = points.shape[0]
    p, _ = _solve(p0, points, max(float(e0 @ e0) / n, _S2_FLOOR), prior, active, max_iterations)
    e = wall_residuals(p, points)
    s2 = max(float(e @ e) / dof, _S2_FLOOR)
    p, cost = _solve(p, points, s2, prior, active, max_iterations)
    modes = [(cost, p)]
    if multistart:
        q, cost_q = _solve(
            _mirror(p, x_bar, prior[0][2:4]), points, s2, prior, active, max_iterations
        )
        modes.append((cost_q, q))
    return modes


def _mixture(
    modes: list[tuple[float, FloatArray]],
    points: FloatArray,
    prior: tuple[FloatArray, FloatArray],
    active: NDArray[np.bool_],
    dof: int,
) -> tuple[FloatArray, FloatArray, float]:
    """One Gaussian for the local minima: moment-matched mean (7,), covariance (7, 7), s².

    Mode j (cost C_j in χ² units) weighs w_j ∝ exp(−C_j/2) and has the
    Laplace covariance Σ_j = (JᵀJ/s² + Λ)⁻¹; the result is μ = Σ w_j p_j,
    Σ = Σ w_j (Σ_j + (p_j − μ)(p_j − μ)ᵀ).  Far from the centre the mirror mode
    costs much more and drops out; near it the two tilt modes are equally
    good and their spread enters the covariance.
    """
    costs = np.array([c for c, _ in modes])
    w = np.exp(-0.5 * (costs - costs.min()))
    w /= w.sum()
    params = np.array([m for _, m in modes])
    mu = w @ params
    cov = np.zeros((7, 7))
    rms2 = 0.0
    for wj, pj in zip(w, params, strict=True):
        e, J = wall_residuals_jacobian(pj, points)
        s2 = max(float(e @ e) / dof, _S2_FLOOR)
        Ja = J[:, active]
        cov_j = np.zeros((7, 7))
        cov_j[np.ix_(active, active)] = np.linalg.inv(Ja.T @ Ja / s2 + np.diag(prior[1][active]))
        d = pj - mu
        cov += wj * (cov_j + np.outer(d, d))
        rms2 += wj * float(e @ e) / dof
    return mu, cov, rms2


def _mirror(p: FloatArray, x_bar: float, tilt_mean: FloatArray) -> FloatArray:
    """The start with the tilt reflected about its prior mean, axis kept where the ring is (x = x̄)."""
    q = p.copy()
    q[2:4] = 2.0 * tilt_mean - p[2:4]
    q[:2] = p[:2] + x_bar * (np.tan(p[2:4]) - np.tan(q[2:4]))
    return q
