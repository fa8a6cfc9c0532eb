"""Pipe pieces of the graph: when a new one starts, and what each became.

A piece is one straight stretch of pipe with its own axis frame ``A(j)``
(``T_map_axis``: x along the axis in the direction of travel) and radius
``R(j)``.  A keyframe's local fit joins the current piece unless its axis
direction has turned by more than ``max_angle_rad`` from the piece's, or the
piece is already longer than ``max_length_m`` (a long piece would hide a slow
curve); then a new piece starts.  A turn within three sigmas of the fit's
direction is noise, not a turn.

The turn is measured twice, and either one starts a piece: in the map frame
of the graph's current estimate, and in the dead reckoning's frame (the fit's
base direction rotated by the IMU's orientation alone, against the mean of the
piece's first :data:`REFERENCE_FITS` fits there).  The second is what sees a
small joint deflection: the robot turns with the pipe, the gyro sees it, but
the graph, holding the fits to the piece's one axis, turns its estimate of the
robot back within a few keyframes, so in the map frame the fits stop turning
(sewer-92's 0.43° joint at 17.2 m: 0.03° in the map frame a metre on, 0.55° in
the dead reckoning's).  Over one piece (at most ``max_length_m``) the dead
reckoning's own drift stays well below ``max_angle_rad``.  The estimator starts a
piece only when two consecutive fits agree on its direction, so one stray
fit inside a bend does not become a piece.
"""

from __future__ import annotations

from dataclasses import dataclass

import gtsam
import numpy as np
from numpy.typing import NDArray

from pipeslam.errors import EstimationError
from pipeslam.factors.continuity import bend_geometry
from pipeslam.factors.keys import A, R
from pipeslam.products import PieceEstimate

__all__ = ["REFERENCE_FITS", "Piece", "PieceTracker"]

REFERENCE_FITS = 5  # a piece's direction in the dead reckoning's frame: the mean of its first fits'


@dataclass(slots=True)
class Piece:
    index: int
    direction_map: NDArray[np.float64]
    direction_dr_sum: NDArray[np.float64]  # sum of the first fits' unit directions, dead reckoning frame
    start_distance_m: float
    end_distance_m: float
    radius_m: float
    last_keyframe: int = -1
    n_fits: int = 1
    n_dr: int = 1
    T_map_axis: NDArray[np.float64] | None = None
    radius_sigma_m: float = float("nan")


def _add_reference(piece: Piece, direction_dr: NDArray[np.float64]) -> None:
    """Count one of the piece's first :data:`REFERENCE_FITS` fits into its dead-reckoning direction."""
    if piece.n_dr >= REFERENCE_FITS:
        return
    d = direction_dr / np.linalg.norm(direction_dr)
    piece.direction_dr_sum = piece.direction_dr_sum + (d if d @ piece.direction_dr_sum >= 0 else -d)
    piece.n_dr += 1


class PieceTracker:
    """Assigns local fits to pipe pieces, creating pieces as the pipe changes."""

    def __init__(self, max_angle_rad: float, max_length_m: float, n_sigma: float = 3.0):
        self.max_angle_rad = max_angle_rad
        self.n_sigma = n_sigma
        self.max_length_m = max_length_m
        self.pieces: list[Piece] = []

    @property
    def current(self) -> Piece | None:
        return self.pieces[-1] if self.pieces else None

    def accepts(
        self, reference_map: NDArray[np.float64], direction_map: NDArray[np.float64], sigma_direction_rad: float
    ) -> bool:
        """Whether a fit's map-frame axis direction continues ``reference_map`` (unit).

        It turns away when the angle between them exceeds both ``max_angle_rad``
        and ``n_sigma`` times the fit's direction sigma (a noisy fit must not
        split a straight pipe into many pieces).
        """
        d = direction_map / np.linalg.norm(direction_map)
        angle = np.arccos(np.clip(abs(float(d @ reference_map)), -1.0, 1.0))
        return bool(angle <= max(self.max_angle_rad, self.n_sigma * sigma_direction_rad))

    def continues(
        self,
        direction_map: NDArray[np.float64],
        direction_dr: NDArray[np.float64],
        sigma_direction_rad: float,
        distance_m: float,
    ) -> bool:
        """Whether the fit belongs to the current piece (same direction in both frames, piece not too long)."""
        piece = self.current
        if piece is None or distance_m - piece.start_distance_m > self.max_length_m:
            return False
        reference_dr = piece.direction_dr_sum / np.linalg.norm(piece.direction_dr_sum)
        return self.accepts(piece.direction_map, direction_map, sigma_direction_rad) and self.accepts(
            reference_dr, direction_dr, sigma_direction_rad
        )

    def extend(self, distance_m: float, keyframe: int, direction_dr: NDArray[np.float64]) -> Piece:
        """Add one more fit (keyframe) to the current piece, with its direction in the dead reckoning's frame."""
        piece = self.pieces[-1]
        piece.end_distance_m = distance_m
        piece.last_keyframe = keyframe
        piece.n_fits += 1
        _add_reference(piece, direction_dr)
        return piece

    def start(
        self,
        direction_map: NDArray[np.float64],
        direction_dr: NDArray[np.float64],
        radius_m: float,
        distance_m: float,
        keyframe: int,
    ) -> Piece:
        """A new piece whose first fit is at ``keyframe``."""
        d = direction_map / np.linalg.norm(direction_map)
        d_dr = direction_dr / np.linalg.norm(direction_dr)
        new = Piece(len(self.pieces), d, d_dr, distance_m, distance_m, radius_m, keyframe)
        self.pieces.append(new)
        return new

    @staticmethod
    def initial_axis_frame(T_map_base: NDArray, point_base: NDArray, direction_base: NDArray) -> NDArray:
        """``T_map_axis`` of a fitted axis: x along it, z the map's up made perpendicular, origin at the fit point."""
        x = T_map_base[:3, :3] @ direction_base
        x = x / np.linalg.norm(x)
        up = np.array([0.0, 0.0, 1.0])
        z = up - (up @ x) * x
        if np.linalg.norm(z) < 1e-6:  # vertical pipe: any perpendicular will do
            z = np.cross(x, [1.0, 0.0, 0.0])
        z = z / np.linalg.norm(z)
        T = np.eye(4)
        T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
        T[:3, 3] = T_map_base[:3, :3] @ point_base + T_map_base[:3, 3]
        return T

    def remember(self, values: gtsam.Values) -> None:
        """Keep the latest estimate of every piece still in ``values`` (online pieces leave the window)."""
        for piece in self.pieces:
            if values.exists(A(piece.index)):
                piece.T_map_axis = values.atPose3(A(piece.index)).matrix()
            if values.exists(R(piece.index)):
                piece.radius_m = float(values.atVector(R(piece.index))[0])

    def estimates(self, radius_sigmas: dict[int, float], bend_min_deg: float) -> list[PieceEstimate]:
        """The pieces as :class:`PieceEstimate`, chainage from the distance travelled.

        A straight piece whose axis turned by more than ``bend_min_deg`` from the
        previous piece's follows a bend: it carries the bend's angle and, where
        :func:`~pipeslam.factors.continuity.bend_geometry` finds the arc, its
        radius (axial ends from the distance travelled, the axis frame's
        origin at each piece's first fit).
        """
        out = []
        for piece in self.pieces:
            if piece.T_map_axis is None:
                continue
            angle_deg, bend_radius = None, None
            prev = self.pieces[piece.index - 1] if piece.index > 0 else None
            if prev is not None and prev.T_map_axis is not None:
                cos_t = float(np.clip(prev.T_map_axis[:3, 0] @ piece.T_map_axis[:3, 0], -1.0, 1.0))
                if np.degrees(np.arccos(cos_t)) > bend_min_deg:
                    angle_deg = float(np.degrees(np.arccos(cos_t)))
                    try:
                        geometry = bend_geometry(
                            gtsam.Pose3(prev.T_map_axis), gtsam.Pose3(piece.T_map_axis),
                            prev.end_distance_m - prev.start_distance_m, 0.0,
                        )
                        bend_radius = geometry.radius_m
                    except EstimationError:
                        bend_radius = None
            out.append(
                PieceEstimate(
                    index=piece.index,
                    kind="straight",
                    start_m=piece.start_distance_m,
                    end_m=piece.end_distance_m,
                    T_map_axis=piece.T_map_axis,
                    radius_m=piece.radius_m,
                    radius_sigma_m=radius_sigmas.get(piece.index, float("nan")),
                    bend_angle_deg=angle_deg,
                    bend_radius_m=bend_radius,
                )
            )
        return out
