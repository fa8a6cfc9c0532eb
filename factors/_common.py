"""Small helpers shared by the factor modules: pose access, noise models, kernels."""

from __future__ import annotations

from typing import Literal

import gtsam
import numpy as np
from numpy.typing import ArrayLike, NDArray

from pipeslam.errors import ConfigError, InputError

__all__ = [
    "FREE_SIGMA",
    "Kernel",
    "as_pose3",
    "check_points",
    "check_sigmas",
    "cross_rows",
    "diagonal_noise",
    "pose_rt",
    "robust_residual",
    "scale_rows",
    "with_kernel",
]

FloatArray = NDArray[np.float64]
Kernel = Literal["none", "huber", "cauchy"]

#: Standard deviation given to a "free" component of a built-in factor
#: (axial position, roll about an axis, translation of a rotation-only factor).
#: Its information 1e-12 is negligible next to any real constraint while the
#: factor stays full rank.
FREE_SIGMA = 1.0e6


def pose_rt(values: gtsam.Values, key: int) -> tuple[FloatArray, FloatArray]:
    """Rotation (3, 3) and translation (3,) of the ``Pose3`` stored at ``key``."""
    pose = values.atPose3(key)
    return pose.rotation().matrix(), pose.translation()


def as_pose3(T: gtsam.Pose3 | ArrayLike, name: str) -> gtsam.Pose3:
    """A ``gtsam.Pose3`` from a Pose3 or a 4×4 homogeneous matrix ``name``."""
    if isinstance(T, gtsam.Pose3):
        return T
    M = np.asarray(T, dtype=float)
    if M.shape != (4, 4):
        raise InputError(f"{name} must be a 4x4 transform, got shape {M.shape}")
    return gtsam.Pose3(M)


def cross_rows(a: FloatArray, b: FloatArray) -> FloatArray:
    """Row-wise ``a × b`` of (N, 3) or (3,) arrays; ``np.cross`` costs ~50 µs a call here."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def check_points(points: ArrayLike, name: str) -> FloatArray:
    """``points`` as a contiguous float (N, 3) array with N ≥ 1, all finite."""
    p = np.ascontiguousarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] == 0 or not np.all(np.isfinite(p)):
        raise InputError(f"{name} must be finite (N, 3), got shape {p.shape}")
    return p


def scale_rows(weights: FloatArray | None, *blocks: FloatArray) -> None:
    """Multiply each Jacobian block's rows (N, k) by ``weights`` (N,) in place; None leaves them."""
    if weights is None:
        return
    for block in blocks:
        block *= weights[:, None]


def check_sigmas(sigmas: ArrayLike, name: str, size: int) -> FloatArray:
    """Sigmas (size,) from a scalar or a (size,) array; all finite and > 0."""
    s = np.asarray(sigmas, dtype=float)
    if s.ndim == 0:
        s = np.full(size, float(s))
    if s.shape != (size,):
        raise InputError(f"{name} must be a scalar or shape ({size},), got shape {s.shape}")
    if not np.all(np.isfinite(s)) or np.any(s <= 0.0):
        raise InputError(f"{name} must be finite positive sigmas, got {s.tolist()}")
    return s


def diagonal_noise(sigmas: ArrayLike, name: str, size: int) -> gtsam.noiseModel.Diagonal:
    """``noiseModel.Diagonal.Sigmas`` of :func:`check_sigmas`."""
    return gtsam.noiseModel.Diagonal.Sigmas(check_sigmas(sigmas, name, size))


def with_kernel(
    noise: gtsam.noiseModel.Base, kernel: Kernel, width: float
) -> gtsam.noiseModel.Base:
    """Wrap ``noise`` in ``noiseModel.Robust`` with a Huber or Cauchy kernel.

    ``width`` is the kernel's threshold in whitened units (sigmas): Huber is
    quadratic below it and linear above; Cauchy's weight is 1/(1 + (e/width)²).
    ``kernel="none"`` returns ``noise`` unchanged.
    """
    if kernel == "none":
        return noise
    if not width > 0.0:
        raise ConfigError(f"robust kernel width must be > 0, got {width}")
    est: gtsam.noiseModel.mEstimator.Base
    if kernel == "huber":
        est = gtsam.noiseModel.mEstimator.Huber.Create(width)
    elif kernel == "cauchy":
        est = gtsam.noiseModel.mEstimator.Cauchy.Create(width)
    else:
        raise ConfigError(f"robust kernel must be none, huber or cauchy, got {kernel!r}")
    return gtsam.noiseModel.Robust.Create(est, noise)


def robust_residual(u: FloatArray, kernel: Kernel, width: float) -> tuple[FloatArray, FloatArray]:
    """Per-residual robust kernel as a square-root loss: ``ψ(u)`` and ``dψ/du``.

    GTSAM's ``noiseModel.Robust`` weighs a factor's whole error vector by one
    weight, so a vectorised factor with many points robustifies each whitened
    residual ``u`` (sigmas) itself: it returns ``ψ(u)`` with ``ψ(u)² = 2ρ(u)``
    (ρ the Huber or Cauchy loss of threshold ``width``), whose least squares
    is the robust cost.  Huber: ``ψ = u`` for ``|u| ≤ k``, else
    ``sign(u)·√(2k|u| − k²)``.  Cauchy: ``ψ = sign(u)·c·√(log(1 + u²/c²))``.
    ``kernel="none"`` gives ``ψ = u``.
    """
    if kernel == "none":
        return u, np.ones_like(u)
    if not width > 0.0:
        raise ConfigError(f"robust kernel width must be > 0, got {width}")
    a = np.abs(u)
    sign = np.where(u < 0.0, -1.0, 1.0)
    if kernel == "huber":
        big = a > width
        root = np.sqrt(np.where(big, 2.0 * width * a - width**2, 1.0))
        return np.where(big, sign * root, u), np.where(big, width / root, 1.0)
    if kernel == "cauchy":
        x = a / width
        log1p = np.log1p(x**2)
        root = np.sqrt(log1p)
        tiny = x < 1e-4
        safe_root = np.where(tiny, 1.0, root)
        dpsi = np.where(tiny, 1.0 - 0.75 * x**2, x / ((1.0 + x**2) * safe_root))
        return sign * width * root, dpsi
    raise ConfigError(f"robust kernel must be none, huber or cauchy, got {kernel!r}")
