"""Shared test helpers: random poses and numerical Jacobians on the manifold."""

from __future__ import annotations

import gtsam
import numpy as np

POSE_CHARS = {"x", "a", "b"}


def random_pose(rng: np.random.Generator, rot: float = 0.5, trans: float = 2.0) -> gtsam.Pose3:
    """A pose Exp([ω, v]) with ω ~ N(0, rot²), v ~ N(0, trans²) per component."""
    return gtsam.Pose3.Expmap(np.concatenate([rng.normal(0, rot, 3), rng.normal(0, trans, 3)]))


def _perturbed(values: gtsam.Values, key: int, k: int, h: float) -> gtsam.Values:
    out = gtsam.Values(values)
    if chr(gtsam.Symbol(key).chr()) in POSE_CHARS:
        d = np.zeros(6)
        d[k] = h
        out.update(key, values.atPose3(key).compose(gtsam.Pose3.Expmap(d)))
    else:
        v = np.array(values.atVector(key), dtype=float)
        v[k] += h
        out.update(key, v)
    return out


def key_dim(key: int, values: gtsam.Values) -> int:
    """Tangent dimension of ``key``: 6 for poses, the vector's length otherwise."""
    if chr(gtsam.Symbol(key).chr()) in POSE_CHARS:
        return 6
    return int(np.asarray(values.atVector(key)).size)


def jacobians(factor, values: gtsam.Values, h: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Whitened Jacobian from ``linearize`` and its central difference on the manifold.

    Pose keys (symbols x, a, b) are perturbed as ``T·Exp(h e_k)``, vector keys additively.
    Returns (analytic, numeric), each (dim, Σ key dims), columns in ``factor.keys()`` order.
    """
    analytic, _ = factor.linearize(values).jacobian()
    cols = []
    for key in factor.keys():
        for k in range(key_dim(key, values)):
            plus = factor.whitenedError(_perturbed(values, key, k, h))
            minus = factor.whitenedError(_perturbed(values, key, k, -h))
            cols.append((plus - minus) / (2 * h))
    return analytic, np.column_stack(cols)


def assert_jacobians_match(factor, values: gtsam.Values, rtol: float = 1e-6) -> None:
    analytic, numeric = jacobians(factor, values)
    scale = max(1.0, float(np.abs(numeric).max()))
    np.testing.assert_allclose(analytic, numeric, rtol=0, atol=rtol * scale)


def wall_points_base(
    rng: np.random.Generator,
    T_map_axis: gtsam.Pose3,
    radius: float,
    T_map_base: gtsam.Pose3,
    n: int,
    sigma: float = 0.0,
    span: tuple[float, float] = (0.5, 3.0),
) -> np.ndarray:
    """(n, 3) wall points in the base frame: on the cylinder ahead of the pose, radial noise σ."""
    x_base_in_axis = T_map_axis.transformTo(T_map_base.translation())[0]
    x = x_base_in_axis + rng.uniform(*span, n)
    theta = rng.uniform(-np.pi, np.pi, n)
    rho = radius + rng.normal(0.0, sigma, n) if sigma > 0 else np.full(n, radius)
    q = np.column_stack([x, rho * np.cos(theta), rho * np.sin(theta)])
    M_axis = T_map_axis.matrix()
    points_map = q @ M_axis[:3, :3].T + M_axis[:3, 3]
    M_base_inv = T_map_base.inverse().matrix()
    return points_map @ M_base_inv[:3, :3].T + M_base_inv[:3, 3]
