"""ICP information restricted to the cylinder-blind twists (axial slide, roll)."""

from __future__ import annotations

import numpy as np
import pytest
from pipeslam.factors.icp_blind import cylinder_blind_information

from pipeslam.errors import InputError


def _random_info(rng: np.random.Generator) -> np.ndarray:
    A = rng.normal(size=(6, 6))
    return A @ A.T + 0.1 * np.eye(6)


def test_keeps_the_information_on_the_blind_twists_and_nothing_across() -> None:
    rng = np.random.default_rng(3)
    info = _random_info(rng)
    d = rng.normal(size=3)
    d /= np.linalg.norm(d)
    p = rng.normal(size=3)
    kept = cylinder_blind_information(info, d, p, floor_rel=0.0)
    xi_roll = np.concatenate([d, np.cross(p, d)])
    xi_axial = np.concatenate([np.zeros(3), d])
    for xi in (xi_roll, xi_axial):  # same quadratic form on the blind twists
        np.testing.assert_allclose(xi @ kept @ xi, xi @ info @ xi, rtol=1e-12)
    np.testing.assert_allclose(xi_roll @ kept @ xi_axial, xi_roll @ info @ xi_axial, rtol=1e-12)
    # a lateral slide and a tilt about a perpendicular through the axis point carry nothing
    e = np.cross(d, rng.normal(size=3))
    e /= np.linalg.norm(e)
    for xi in (np.concatenate([np.zeros(3), e]), np.concatenate([e, np.cross(p, e)])):
        assert abs(xi @ kept @ xi) < 1e-12 * np.abs(info).max()
    assert np.linalg.matrix_rank(kept, tol=1e-9 * np.abs(kept).max()) == 2


def test_floor_makes_it_positive_definite() -> None:
    kept = cylinder_blind_information(_random_info(np.random.default_rng(4)), [1.0, 0, 0], [0, 0.1, 0])
    np.linalg.cholesky(kept)


def test_rejects_wrong_shapes() -> None:
    with pytest.raises(InputError, match=r"needs \(6, 6\), \(3,\), \(3,\)"):
        cylinder_blind_information(np.eye(3), [1.0, 0, 0], [0, 0, 0])
