"""A keyframe's pipe-axis factors: its local cylinder fit tied to the current pipe piece.

The keyframe's wall points (base frame, over ``estimator.axis_window_m``
ahead) are fitted by a cylinder (:func:`pipeslam.cylinder.fit_cylinder`). An
accepted fit ties the pose ``X(k)`` to the current piece's axis frame ``A(j)``
(``T_map_axis``) by the exact axis-line factor
(:mod:`pipeslam.factors.axis_line`, the fit's own 4×4 covariance plus the
keyframe's frame misregistration) and adds a prior on the piece's radius
``R(j)``. A fit is refused when its residual scale σ0 exceeds
``estimator.axis_max_misfit`` times the median point σ (a bend, junction or
debris: the ring graph then tries the keyframe as part of a bend,
:mod:`pipeslam.estimation.bends`), or when its direction σ exceeds
``estimator.axis_max_sigma_deg``.

Which piece a fit joins is :class:`pipeslam.estimation.pieces.PieceTracker`'s
decision, made on the fit's direction in the map frame (``R_map_base · d_base``
at the keyframe's starting pose). A first fit in a new direction waits for the
next keyframe to confirm it; two consecutive fits that agree start a new piece
at the first of them, with a gauge factor on its axis frame's roll and axial
origin and a continuity factor to the previous piece: a joint (origin on the
previous axis, small deflection) when the pieces' fits are on consecutive
keyframes and turn by at most ``estimator.joint_max_deflection_deg``, else a
bend (coplanar axes).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import gtsam
import numpy as np
from numpy.typing import NDArray

from pipeslam.config import EstimatorConfig, LidarFrontendConfig
from pipeslam.cylinder import CylinderFit, fit_cylinder
from pipeslam.errors import PipeslamError
from pipeslam.estimation.bends import BendTracker
from pipeslam.estimation.pieces import Piece, PieceTracker
from pipeslam.factors.axis_line import (
    axis_line_measurement,
    make_axis_line_factor,
    radius_measurement_sigma,
)
from pipeslam.factors.continuity import make_bend_factor, make_joint_factor
from pipeslam.factors.cylinder import make_axis_pose_gauge_factor
from pipeslam.factors.keys import A, R, X
from pipeslam.frontend.ring_frame_offsets import refit_radius_per_frame
from pipeslam.geometry import invert

__all__ = ["AxisFactors"]

log = logging.getLogger(__name__)


@dataclass(slots=True)
class _LineFit:
    """One keyframe's accepted local axis fit (base frame) and where it points in the map."""

    keyframe: int
    direction_base: NDArray[np.float64]
    point_base: NDArray[np.float64]
    basis: NDArray[np.float64]
    covariance: NDArray[np.float64]
    radius_m: float
    sigma_radius_m: float
    direction_map: NDArray[np.float64]
    direction_dr: NDArray[np.float64]
    sigma_direction_rad: float
    distance_m: float


class AxisFactors:
    """The pipe pieces and each keyframe's axis-line, radius, gauge and continuity factors.

    Parameters
    ----------
    est : EstimatorConfig
        The estimator's settings (``axis_*``, ``radius_*``, ``joint_*``, ``piece_*``).
    lidar : LidarFrontendConfig or None
        The LiDAR front end's settings (minimum fit points, keyframe spacing);
        None for the ring, which uses 30 points and the estimator's spacing.
    ring_axis_base : (3,) array or None
        Ring only: the ring's optical axis in the base frame (``T_base_ring[:3, 0]``),
        along which each ring frame's centre is freed in the radius refit.
    bends : BendTracker or None
        Ring only: where a keyframe's wall misfits a cylinder it is tried as part of a bend.
    """

    def __init__(
        self,
        est: EstimatorConfig,
        lidar: LidarFrontendConfig | None,
        ring_axis_base: NDArray[np.float64] | None = None,
        bends: BendTracker | None = None,
    ):
        self._est = est
        self._lidar = lidar
        self._ring_axis_base = ring_axis_base
        self._bends = bends
        self.pieces = PieceTracker(np.radians(est.piece_max_angle_deg), est.piece_max_length_m)
        self.last_fit: CylinderFit | None = None  # the last accepted fit (base frame): the next one's start
        self.wall_keyframe = -1  # the last keyframe whose axis-line factor is in the graph
        self._candidate: _LineFit | None = None
        self._last_axis_map: tuple[NDArray[np.float64], NDArray[np.float64], float] | None = None

    def add(
        self,
        factors: gtsam.NonlinearFactorGraph,
        values: gtsam.Values,
        stamps: dict[int, float],
        current: gtsam.Values,
        k: int,
        T_init: NDArray[np.float64],
        R_dr_base: NDArray[np.float64],
        points: NDArray[np.float64],
        sigma: NDArray[np.float64],
        distance: float,
        n_frames: int,
        point_frame: NDArray[np.int64] | None = None,
    ) -> None:
        """Fit the keyframe's wall ``points`` (base frame) and add its factors on X(k), A(j), R(j).

        ``T_init`` is X(k)'s starting pose ``T_map_base``; ``R_dr_base`` its
        orientation from the dead reckoning alone (where a piece's turn is
        judged, :mod:`pipeslam.estimation.pieces`); ``current`` the
        smoother's running estimate; new variables go into ``values`` and
        their travel distance into ``stamps``.
        """
        est_cfg = self._est
        cfg = self._lidar
        min_points = cfg.fit_min_points if cfg is not None else 30
        if len(points) < min_points:
            return
        try:
            fit = fit_cylinder(points, sigmas=sigma, init=self.last_fit)
        except PipeslamError as err:
            log.debug("keyframe %d: no axis fit (%s)", k, err)
            self.last_fit = None
            self._add_bend(factors, values, stamps, current, k, T_init, points, sigma, distance)
            return
        misfit = fit.sigma0_m / float(np.median(sigma[fit.inliers]))
        if misfit > self._est.axis_max_misfit:  # not a straight cylinder here (bend, junction, debris)
            log.debug("keyframe %d: no axis factor, misfit %.1f of the point noise", k, misfit)
            self.last_fit = None
            self._add_bend(factors, values, stamps, current, k, T_init, points, sigma, distance)
            return
        basis, cov = axis_line_measurement(
            fit, points, n_frames, sigma_scale=est_cfg.axis_sigma_scale, floor_direction_rad=np.radians(
                est_cfg.axis_sigma_floor_deg), floor_offset_m=est_cfg.axis_sigma_floor_m, jitter_m=est_cfg.keyframe_jitter_m,
        )
        sig_dir = float(np.sqrt(0.5 * (cov[0, 0] + cov[1, 1])))
        if not sig_dir <= np.radians(est_cfg.axis_max_sigma_deg):  # e.g. one ring while standing still
            log.debug("keyframe %d: no axis factor, direction sigma %.1f deg", k, np.degrees(sig_dir))
            return
        self.last_fit = fit
        d_base = fit.direction if fit.direction[0] >= 0 else -fit.direction
        self._last_axis_map = (T_init[:3, :3] @ fit.point + T_init[:3, 3], T_init[:3, :3] @ d_base, fit.radius_m)
        if point_frame is not None and len(np.unique(point_frame)) > 1:  # rings: each frame's centre free
            assert self._ring_axis_base is not None
            fit = refit_radius_per_frame(fit, points, sigma, point_frame, self._ring_axis_base)
        sig_r = radius_measurement_sigma(fit, points, (cfg or est_cfg).keyframe_distance_m,
                                         est_cfg.radius_sigma_scale, est_cfg.radius_sigma_correlated_m)
        line = _LineFit(k, d_base, fit.point, basis, cov, fit.radius_m, sig_r, T_init[:3, :3] @ d_base,
                        R_dr_base @ d_base, sig_dir, distance)
        cand, self._candidate = self._candidate, None
        if self.pieces.continues(line.direction_map, line.direction_dr, sig_dir, distance):
            piece = self.pieces.extend(distance, k, line.direction_dr)
        elif cand is not None and cand.keyframe == k - 1 and self.pieces.accepts(
            cand.direction_map / np.linalg.norm(cand.direction_map), line.direction_map, sig_dir
        ):  # two consecutive fits agree: a new piece starts at the first of them
            piece = self._start_piece(factors, values, current, cand, T_init)
            self.pieces.extend(distance, k, line.direction_dr)
            self._add_line(factors, piece.index, cand)
        else:  # a first fit in a new direction waits for the next one to confirm it
            self._candidate = line
            return
        self._add_line(factors, piece.index, line)
        self.wall_keyframe = k
        stamps[A(piece.index)] = distance
        stamps[R(piece.index)] = distance

    def _add_bend(self, factors, values, stamps, current, k, T_init, points, sigma, distance) -> None:
        """Ring: a keyframe that misfits a cylinder tried as part of a bend (:mod:`pipeslam.estimation.bends`)."""
        if self._bends is None:
            return
        axis = None
        if self._last_axis_map is not None:
            p_map, d_map, radius = self._last_axis_map
            R_t = T_init[:3, :3].T
            axis = (R_t @ (p_map - T_init[:3, 3]), R_t @ d_map, radius)
        if self._bends.add(factors, values, stamps, current, k, T_init, points, sigma, distance, axis):
            log.debug("keyframe %d: torus factor on bend %d", k, self._bends.n_bends - 1)

    def _start_piece(self, factors, values, current, cand: _LineFit, T_init) -> Piece:
        """A new piece from a confirmed fit: its axis frame, radius, gauge and continuity factors."""
        piece = self.pieces.start(cand.direction_map, cand.direction_dr, cand.radius_m, cand.distance_m, cand.keyframe)
        T_cand = current.atPose3(X(cand.keyframe)).matrix() if current.exists(X(cand.keyframe)) else T_init
        T_map_axis = self.pieces.initial_axis_frame(T_cand, cand.point_base, cand.direction_base)
        values.insert(A(piece.index), gtsam.Pose3(T_map_axis))
        values.insert(R(piece.index), np.array([cand.radius_m]))
        # the axis frame's roll and axial origin are pure gauge; a firm tie to the first fit's
        # pose keeps the fixed-lag system well conditioned (σ = 1 made iSAM2 call it
        # indeterminate) without anchoring the encoder scale in the map (factors.cylinder)
        T_base_axis = gtsam.Pose3(invert(T_cand) @ T_map_axis)
        factors.add(make_axis_pose_gauge_factor(X(cand.keyframe), A(piece.index), T_base_axis, 0.01, 0.01))
        if piece.index > 0:
            estimate = gtsam.Values(current)
            estimate.insert(A(piece.index), gtsam.Pose3(T_map_axis))
            if estimate.exists(A(piece.index - 1)):
                factors.add(self._continuity_factor(piece.index, cand.keyframe, estimate))
        return piece

    @staticmethod
    def _add_line(factors: gtsam.NonlinearFactorGraph, j: int, line: _LineFit) -> None:
        """The fit's axis-line factor on X(k), A(j) and its radius prior on R(j)."""
        factors.add(make_axis_line_factor(X(line.keyframe), A(j), line.direction_base, line.point_base, line.basis,
                                          line.covariance))
        factors.add(gtsam.PriorFactorVector(R(j), np.array([line.radius_m]),
                                            gtsam.noiseModel.Isotropic.Sigma(1, line.sigma_radius_m)))

    def _continuity_factor(self, j: int, k: int, estimate: gtsam.Values) -> gtsam.NonlinearFactor:
        """Joint (small deflection, fits on consecutive keyframes) or bend (coplanar axes) factor."""
        est = self._est
        x_prev = estimate.atPose3(A(j - 1)).rotation().matrix()[:, 0]
        x_new = estimate.atPose3(A(j)).rotation().matrix()[:, 0]
        angle = np.degrees(np.arccos(np.clip(float(x_prev @ x_new), -1.0, 1.0)))
        contiguous = self.pieces.pieces[j - 1].last_keyframe == k - 1
        if contiguous and angle <= est.joint_max_deflection_deg:
            return make_joint_factor(A(j - 1), A(j), np.radians(est.joint_sigma_deflection_deg), est.joint_sigma_offset_m)
        return make_bend_factor(A(j - 1), A(j), est.joint_sigma_offset_m)
