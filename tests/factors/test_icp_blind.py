"""ICP information restricted to the cylinder-blind twists (axial slide, roll)."""

from __future__ import annotations

import numpy as np
import pytest
from pipeslam.factors.icp_blind import cylinder_blind_information

from pipeslam.errors import InputError


def _random_info(rng: np.random.Generator) -> np.ndarray:
    A = rng.normal(size=(6, 6))
    return A @ A.T + 0.1 * np.eye(6)


def _blind_rows(d: np.ndarray, p: np.ndarray) -> np.ndarray:
    """(2, 6) roll and axial-slide coordinates of a twist (the module's ``L``)."""
    return np.vstack([np.concatenate([d, np.zeros(3)]), np.concatenate([np.cross(p, d), d])])


def test_keeps_the_marginal_axial_information_and_nothing_else() -> None:
    rng = np.random.default_rng(3)
    info = _random_info(rng)
    d = rng.normal(size=3)
    d /= np.linalg.norm(d)
    p = rng.normal(size=3)
    kept = cylinder_blind_information(info, d, p, floor_rel=0.0)
    N = np.column_stack([np.concatenate([d, np.cross(p, d)]), np.concatenate([np.zeros(3), d])])
    L = _blind_rows(d, p)
    np.testing.assert_allclose(L @ N, np.eye(2), atol=1e-12)
    # the kept information about the axial slide is the inverse of its marginal variance
    marginal_var = (L @ np.linalg.inv(info) @ L.T)[1, 1]
    assert N[:, 1] @ kept @ N[:, 1] == pytest.approx(1.0 / marginal_var, rel=1e-9)
    # the roll, a lateral slide and a tilt about a perpendicular through the axis point carry nothing
    e = np.cross(d, rng.normal(size=3))
    e /= np.linalg.norm(e)
    for xi in (N[:, 0], np.concatenate([np.zeros(3), e]), np.concatenate([e, np.cross(p, e)])):
        assert abs(xi @ kept @ xi) < 1e-12 * np.abs(info).max()
    assert np.linalg.matrix_rank(kept, tol=1e-9 * np.abs(kept).max()) == 1
    # never more than the registration claims, in any direction
    assert np.linalg.eigvalsh(info - kept).min() > -1e-9 * np.abs(info).max()


def test_a_slide_correlated_with_the_roll_keeps_its_marginal_sigma() -> None:
    """Slide and roll known only together (a screw; σ 2 mm and 20 mrad, ρ = 0.999): kept axial σ 2 mm.

    Given the roll (which the graph has from the IMU) the registration would claim 0.09 mm.
    """
    d, p = np.array([1.0, 0.0, 0.0]), np.zeros(3)
    cov = np.diag([0.02**2, 1e-6, 1e-6, 0.002**2, 1e-6, 1e-6])  # [rx ry rz tx ty tz]
    cov[0, 3] = cov[3, 0] = 0.999 * 0.02 * 0.002
    kept = cylinder_blind_information(np.linalg.inv(cov), d, p, floor_rel=0.0)
    xi_axial = np.array([0.0, 0, 0, 1.0, 0, 0])
    assert np.sqrt(1.0 / (xi_axial @ kept @ xi_axial)) == pytest.approx(0.002, rel=1e-6)
    conditional = 1.0 / np.linalg.inv(cov)[3, 3]
    assert np.sqrt(conditional) < 1e-4


def test_an_axial_slide_correlated_with_a_tilt_keeps_its_marginal_sigma() -> None:
    """Axial slide and pitch known only together (σ 50 mm each, ρ = 0.999): the kept axial σ is 50 mm."""
    d, p = np.array([1.0, 0.0, 0.0]), np.zeros(3)
    cov = np.diag([1e-6, 0.05**2, 1e-6, 0.05**2, 1e-6, 1e-6])  # [rx ry rz tx ty tz]
    cov[1, 3] = cov[3, 1] = 0.999 * 0.05 * 0.05  # ry with tx
    kept = cylinder_blind_information(np.linalg.inv(cov), d, p, floor_rel=0.0)
    xi_axial = np.array([0.0, 0, 0, 1.0, 0, 0])
    assert np.sqrt(1.0 / (xi_axial @ kept @ xi_axial)) == pytest.approx(0.05, rel=1e-6)
    conditional = 1.0 / np.linalg.inv(cov)[3, 3]  # what the conditional block would claim: 2.2 mm
    assert np.sqrt(conditional) < 0.003


def test_a_slide_with_no_information_keeps_none() -> None:
    """A singular registration (nothing along the axis): the kept information is zero, finite."""
    rng = np.random.default_rng(5)
    A = rng.normal(size=(6, 5))
    A[3] = 0.0  # no row of the Jacobian moves tx: the slide along x is unobserved
    info = A @ A.T
    kept = cylinder_blind_information(info, np.array([1.0, 0, 0]), np.zeros(3), floor_rel=0.0)
    assert np.all(np.isfinite(kept))
    assert np.abs(kept).max() < 1e-12 * np.abs(info).max()


def test_floor_makes_it_positive_definite() -> None:
    kept = cylinder_blind_information(
        _random_info(np.random.default_rng(4)), [1.0, 0, 0], [0, 0.1, 0]
    )
    np.linalg.cholesky(kept)


def test_rejects_wrong_shapes() -> None:
    with pytest.raises(InputError, match=r"needs \(6, 6\), \(3,\), \(3,\)"):
        cylinder_blind_information(np.eye(3), [1.0, 0, 0], [0, 0, 0])
