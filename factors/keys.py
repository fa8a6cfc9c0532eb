"""Variable keys of pipeslam's factor graphs.

``X(k)`` is the ``gtsam.Pose3`` ``T_map_base`` of keyframe k; ``A(j)`` the
``gtsam.Pose3`` ``T_map_axis`` of pipe piece j (x along the pipe axis in the
direction of travel, origin on the axis, roll about x a gauge); ``R(j)`` the
radius of piece j in metres as a size-1 vector value (``np.array([r])``);
``C(0)`` the wheel odometry's calibration ``[scale, yaw, pitch]`` (size-3 vector);
``E(i)`` the axis point at the rim of pipe end i in the map, metres (size-3 vector);
``B(j)`` the ``gtsam.Pose3`` ``T_map_bend`` of bend j (origin at its centre of
curvature, z normal to the bend plane) and ``Q(j)`` its ``[bend radius, pipe radius]``
in metres (size-2 vector); ``G(0)`` the accelerometer's bias over standard gravity in the
base frame (size-3 vector, dimensionless).
"""

from __future__ import annotations

import gtsam

__all__ = ["A", "B", "C", "E", "G", "Q", "R", "X"]


def X(k: int) -> int:
    """Key of keyframe k's pose ``T_map_base`` (``gtsam.symbol('x', k)``)."""
    return int(gtsam.symbol("x", k))


def A(j: int) -> int:
    """Key of pipe piece j's axis frame ``T_map_axis`` (``gtsam.symbol('a', j)``)."""
    return int(gtsam.symbol("a", j))


def R(j: int) -> int:
    """Key of pipe piece j's radius, a size-1 vector in metres (``gtsam.symbol('r', j)``)."""
    return int(gtsam.symbol("r", j))


def C(j: int = 0) -> int:
    """Key of the wheel odometry's calibration ``[s, ψ, θ]``: scale, travel yaw and pitch in base."""
    return int(gtsam.symbol("c", j))


def E(i: int) -> int:
    """Key of pipe end i: its axis point at the rim in the map, a 3-vector in metres (``gtsam.symbol('e', i)``)."""
    return int(gtsam.symbol("e", i))


def B(j: int) -> int:
    """Key of bend j's frame ``T_map_bend`` (``gtsam.symbol('b', j)``)."""
    return int(gtsam.symbol("b", j))


def Q(j: int) -> int:
    """Key of bend j's ``[bend radius, pipe radius]``, a size-2 vector in metres (``gtsam.symbol('q', j)``)."""
    return int(gtsam.symbol("q", j))


def G(j: int = 0) -> int:
    """Key of the accelerometer's bias over g in the base frame, a 3-vector (``gtsam.symbol('g', j)``)."""
    return int(gtsam.symbol("g", j))
