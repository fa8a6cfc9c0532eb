"""The front end's registration as an ICP factor: the encoder check and the blind part kept."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest
from pipeslam.factors.icp_blind import cylinder_blind_information
from pipeslam.factors.keys import X

from pipeslam.errors import EstimationError
from pipeslam.estimation.lidar_icp import IcpCheck
from pipeslam.frontend.icp_information import Registration

_AXIS = (np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 0.1]))  # the axis 10 cm above the base


def _registration(step_m: float, sigmas: np.ndarray) -> Registration:
    T = np.eye(4)
    T[0, 3] = step_m
    info = np.diag(1.0 / sigmas**2)
    lam, vec = np.linalg.eigh(info)
    return Registration(T, info, lam, vec, 1e-3, 1000, 1.0, True, 1e-3)


def _information(factor: gtsam.BetweenFactorPose3) -> np.ndarray:
    return factor.noiseModel().information()


# [rx ry rz tx ty tz]: 2 mm along the axis, tight across it
_SIGMAS = np.array([1e-3, 1e-4, 1e-4, 2e-3, 1e-4, 1e-4])


def test_an_agreeing_registration_keeps_its_blind_information_times_the_scale() -> None:
    check = IcpCheck(0.5, 5, blind_only=True)
    reg = _registration(0.1, _SIGMAS)
    icp = check.factor(X(0), X(1), reg, np.array([0.1, 0.0, 0.0]), 6e-4, 1.0, _AXIS)
    assert icp.z == 0.0 and icp.weight == 0.5 and not icp.slid
    expected = 0.5 * cylinder_blind_information(reg.information, *_AXIS)
    np.testing.assert_allclose(
        _information(icp.factor), expected, rtol=1e-9, atol=1e-9 * expected.max()
    )


def test_a_fit_held_out_of_the_graph_leaves_the_wall_to_the_registration() -> None:
    """The previous keyframe's fit waits as a new piece's candidate: the ICP keeps all six directions."""
    check = IcpCheck(0.5, 5, blind_only=True)
    reg = _registration(0.1, _SIGMAS)
    icp = check.factor(X(0), X(1), reg, np.array([0.1, 0.0, 0.0]), 6e-4, 1.0, _AXIS, wall_in_graph=False)
    np.testing.assert_allclose(_information(icp.factor), 0.5 * reg.information, rtol=1e-9)
    blind = check.factor(X(1), X(2), reg, np.array([0.1, 0.0, 0.0]), 6e-4, 1.0, _AXIS, wall_in_graph=True)
    assert _information(blind.factor)[4, 4] < 1e-6 * _information(icp.factor)[4, 4]  # lateral left to the wall


def test_a_registration_far_from_the_encoder_loses_weight_and_does_not_seed_the_pose() -> None:
    check = IcpCheck(0.5, 5, blind_only=False)
    for _ in range(4):  # a history of agreement: robust scale 1
        check.factor(
            X(0), X(1), _registration(0.1, _SIGMAS), np.array([0.1, 0.0, 0.0]), 6e-4, 1.0, _AXIS
        )
    # 30 mm short; the axial slide of the axis point 0.1 m up is t_x + 0.1·r_y: 14.4 combined sigmas
    icp = check.factor(
        X(1), X(2), _registration(0.07, _SIGMAS), np.array([0.1, 0.0, 0.0]), 6e-4, 1.0, _AXIS
    )
    z = -0.03 / np.sqrt(2e-3**2 + (0.1 * 1e-4) ** 2 + 6e-4**2)
    assert abs(icp.z - z) < 1e-6 * abs(z)
    assert abs(icp.weight - 0.5 / (1.0 + (z / 3.0) ** 2)) < 1e-9
    assert icp.slid


def test_the_encoder_scale_enters_the_check() -> None:
    """The registration equals the dead reckoning scaled by 0.98: no disagreement."""
    check = IcpCheck(1.0, 5, blind_only=True)
    icp = check.factor(
        X(0), X(1), _registration(0.098, _SIGMAS), np.array([0.1, 0.0, 0.0]), 6e-4, 0.98, _AXIS
    )
    assert abs(icp.z) < 1e-9 and icp.weight == 1.0


def test_a_slide_with_no_information_is_never_called_a_disagreement() -> None:
    check = IcpCheck(0.5, 5, blind_only=True)
    sigmas = _SIGMAS.copy()
    sigmas[3] = 1e9  # nothing along the axis
    icp = check.factor(
        X(0), X(1), _registration(0.05, sigmas), np.array([0.1, 0.0, 0.0]), 6e-4, 1.0, _AXIS
    )
    assert abs(icp.z) < 1e-3 and not icp.slid
    assert np.all(np.isfinite(_information(icp.factor)))


def test_registrations_against_a_shared_local_map_count_as_one() -> None:
    """With a 5-keyframe local map each registration keeps a fifth of its information."""
    alone = IcpCheck(0.5, 5, blind_only=True)
    shared = IcpCheck(0.5, 5, blind_only=True, correlated_keyframes=5)
    reg = _registration(0.1, _SIGMAS)
    a = alone.factor(X(0), X(1), reg, np.array([0.1, 0.0, 0.0]), 6e-4, 1.0, _AXIS)
    b = shared.factor(X(0), X(1), reg, np.array([0.1, 0.0, 0.0]), 6e-4, 1.0, _AXIS)
    assert b.weight == pytest.approx(a.weight / 5.0, rel=1e-12)
    np.testing.assert_allclose(_information(b.factor), _information(a.factor) / 5.0, rtol=1e-9)


def test_correlated_keyframes_must_be_positive() -> None:
    with pytest.raises(EstimationError, match="correlated_keyframes must be >= 1, got 0"):
        IcpCheck(0.5, 5, blind_only=True, correlated_keyframes=0)
