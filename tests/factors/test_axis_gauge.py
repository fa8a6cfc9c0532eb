"""The axis frame's gauge must not anchor the encoder scale: it moves with the pose it is tied to."""

from __future__ import annotations

import gtsam
import numpy as np
from pipeslam.factors import make_axis_gauge_factor, make_axis_pose_gauge_factor
from pipeslam.factors.keys import A, X


def _pose_and_axis(d: float) -> tuple[gtsam.Pose3, gtsam.Pose3]:
    """A base pose ``d`` metres down a pipe along map x, tilted 0.6°, and the pipe's axis frame 5 cm off it."""
    T_map_base = gtsam.Pose3(gtsam.Rot3.Ypr(0.0, np.radians(0.6), 0.0), np.array([d, 0.0, 0.1]))
    T_map_axis = gtsam.Pose3(gtsam.Rot3(), np.array([d + 0.2, 0.0, 0.05]))
    return T_map_base, T_map_axis


def _values(T_map_base: gtsam.Pose3, T_map_axis: gtsam.Pose3) -> gtsam.Values:
    values = gtsam.Values()
    values.insert(X(0), T_map_base)
    values.insert(A(0), T_map_axis)
    return values


def test_gauge_follows_a_rescaled_trajectory_but_fixes_the_axial_origin_against_its_pose() -> None:
    """A scale change ``δs`` moves pose and axis ``δs · d`` along the pipe: no error for the pose-tied gauge.

    The map-frame gauge (the old one) charges that shift with ``δs · d / σ``:
    at 100 m a 0.1 % scale change is a 10σ error.  Moving the axis origin
    against the pose still costs ``shift / σ``.
    """
    d, sigma, shift = 100.0, 0.01, 0.1  # δs = 0.1 % at 100 m
    T_map_base, T_map_axis = _pose_and_axis(d)
    T_base_axis = T_map_base.between(T_map_axis)
    tied = make_axis_pose_gauge_factor(X(0), A(0), T_base_axis, sigma, sigma)
    absolute = make_axis_gauge_factor(A(0), T_map_axis, sigma, sigma)
    start = _values(T_map_base, T_map_axis)
    assert tied.error(start) < 1e-18 and absolute.error(start) < 1e-18
    along = np.array([shift, 0.0, 0.0])
    moved = _values(
        gtsam.Pose3(T_map_base.rotation(), T_map_base.translation() + along),
        gtsam.Pose3(T_map_axis.rotation(), T_map_axis.translation() + along),
    )
    assert tied.error(moved) < 1e-12
    np.testing.assert_allclose(absolute.error(moved), 0.5 * (shift / sigma) ** 2, rtol=1e-6)
    slid = _values(T_map_base, gtsam.Pose3(T_map_axis.rotation(), T_map_axis.translation() + along))
    np.testing.assert_allclose(tied.error(slid), 0.5 * (shift / sigma) ** 2, rtol=1e-3)


def test_gauge_leaves_the_fitted_axis_line_free() -> None:
    """Turning the axis by 1-2 cm/m or moving it 5 mm across the pipe costs under 0.05σ: those are the fits' job.

    (Not exactly zero: Pose3's Logmap mixes the turn into the axial error, ``V(ω)⁻¹ t``.)
    """
    T_map_base, T_map_axis = _pose_and_axis(50.0)
    tied = make_axis_pose_gauge_factor(X(0), A(0), T_map_base.between(T_map_axis), 0.01, 0.01)
    turned = T_map_axis.compose(gtsam.Pose3(gtsam.Rot3.Ypr(0.01, -0.02, 0.0), np.array([0.0, 0.003, -0.004])))
    assert tied.error(_values(T_map_base, turned)) < 0.5 * 0.05**2
