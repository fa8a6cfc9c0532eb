"""The pipe-end factor: error, noise along and across the axis, Jacobians."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest
from factor_checks import assert_jacobians_match, random_pose
from pipeslam.factors.keys import E, X
from pipeslam.factors.pipe_end import make_pipe_end_factor

from pipeslam.errors import InputError


def _setup(seed: int) -> tuple[gtsam.Pose3, np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    T = random_pose(rng)
    d = rng.normal(size=3)
    d /= np.linalg.norm(d)
    q = rng.normal(size=3)
    end_map = T.transformFrom(q)
    return T, d, q, np.asarray(end_map)


def test_zero_at_the_truth_and_whitened_by_the_axial_sigma() -> None:
    T, d, q, end_map = _setup(1)
    f = make_pipe_end_factor(X(0), E(0), q, d, 0.002, 0.05)
    values = gtsam.Values()
    values.insert(X(0), T)
    values.insert(E(0), end_map)
    np.testing.assert_allclose(f.unwhitenedError(values), 0.0, atol=1e-12)
    # the end 6 mm further along the axis (in the map): 3 sigma along, nothing across
    values.update(E(0), end_map + 0.006 * (T.rotation().matrix() @ d))
    assert 2.0 * f.error(values) == pytest.approx(9.0, rel=1e-9)
    values.update(
        E(0),
        end_map
        + 0.05
        * (T.rotation().matrix() @ np.cross(d, [0.3, 0.4, 0.5]))
        / np.linalg.norm(np.cross(d, [0.3, 0.4, 0.5])),
    )
    assert 2.0 * f.error(values) == pytest.approx(1.0, rel=1e-9)


def test_jacobians_match_numerical_derivatives() -> None:
    for seed in range(4):
        T, d, q, end_map = _setup(10 + seed)
        f = make_pipe_end_factor(X(3), E(1), q, d, 0.003, 0.04)
        values = gtsam.Values()
        values.insert(X(3), T)
        values.insert(E(1), end_map + np.random.default_rng(seed).normal(0, 0.1, 3))
        assert_jacobians_match(f, values)


def test_rejects_bad_measurements() -> None:
    with pytest.raises(InputError, match=r"finite point \(3,\) and a direction \(3,\)"):
        make_pipe_end_factor(X(0), E(0), [0.0, 0.0], [1.0, 0, 0], 0.01, 0.05)
    with pytest.raises(InputError, match="sigmas must be positive"):
        make_pipe_end_factor(X(0), E(0), [0.0, 0.0, 0.0], [1.0, 0, 0], 0.0, 0.05)
