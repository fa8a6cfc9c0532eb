"""The axial-shift factor: error along the axis only, Jacobians, bad input."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest
from factor_checks import assert_jacobians_match, random_pose
from pipeslam.factors.axial import make_axial_shift_factor
from pipeslam.factors.keys import X

from pipeslam.errors import InputError


def _pair(seed: int) -> tuple[gtsam.Values, np.ndarray, float]:
    """Two random poses, a random axis in base i, and the true shift of base j along it."""
    rng = np.random.default_rng(seed)
    T_i, T_j = random_pose(rng), random_pose(rng)
    d = rng.normal(size=3)
    d /= np.linalg.norm(d)
    values = gtsam.Values()
    values.insert(X(0), T_i)
    values.insert(X(1), T_j)
    shift = float(d @ T_i.transformTo(T_j.translation()))
    return values, d, shift


def test_zero_at_the_truth_and_only_the_axial_component_counts() -> None:
    values, d, shift = _pair(1)
    f = make_axial_shift_factor(X(0), X(1), 2.0 * d, shift, 0.002, kernel="none")
    np.testing.assert_allclose(f.unwhitenedError(values), 0.0, atol=1e-12)
    T_i, T_j = values.atPose3(X(0)), values.atPose3(X(1))
    R_i = T_i.rotation().matrix()
    across = np.cross(d, [0.3, -0.2, 0.9])
    across /= np.linalg.norm(across)
    moved = gtsam.Values(values)
    # base j moved 0.5 m across the axis and turned: nothing measured changes
    moved.update(X(1), gtsam.Pose3(gtsam.Rot3.Expmap([0.3, -0.1, 0.2]) * T_j.rotation(),
                                   T_j.translation() + 0.5 * (R_i @ across)))
    np.testing.assert_allclose(moved.atPose3(X(1)).translation() @ (R_i @ d),
                               T_j.translation() @ (R_i @ d), atol=1e-12)
    assert f.error(moved) == pytest.approx(0.0, abs=1e-18)
    # 6 mm further along the axis: 3 sigma, chi-square 9
    moved.update(X(1), gtsam.Pose3(T_j.rotation(), T_j.translation() + 0.006 * (R_i @ d)))
    assert 2.0 * f.error(moved) == pytest.approx(9.0, rel=1e-9)


def test_jacobians_match_numerical_derivatives() -> None:
    for seed in range(5):
        values, d, shift = _pair(20 + seed)
        f = make_axial_shift_factor(X(0), X(1), d, shift + 0.01 * seed, 0.003, kernel="none")
        assert_jacobians_match(f, values)


def test_robust_kernel_downweights_a_far_outlier() -> None:
    values, d, shift = _pair(3)
    plain = make_axial_shift_factor(X(0), X(1), d, shift + 0.1, 0.002, kernel="none")
    robust = make_axial_shift_factor(X(0), X(1), d, shift + 0.1, 0.002, kernel="cauchy", kernel_width=3.0)
    # Cauchy loss (c²/2) log(1 + (e/c)²) at e = 50 sigma against the quadratic 50²/2
    assert robust.error(values) == pytest.approx(0.5 * 9.0 * np.log1p((50.0 / 3.0) ** 2), rel=1e-6)
    assert plain.error(values) == pytest.approx(0.5 * 50.0**2, rel=1e-6)


def test_rejects_bad_measurements() -> None:
    with pytest.raises(InputError, match=r"finite direction \(3,\) and shift"):
        make_axial_shift_factor(X(0), X(1), [1.0, 0.0], 0.1, 0.01)
    with pytest.raises(InputError, match="sigma must be positive"):
        make_axial_shift_factor(X(0), X(1), [1.0, 0.0, 0.0], 0.1, 0.0)
