"""Variable keys of pipeslam's factor graphs.

``X(k)`` is the ``gtsam.Pose3`` ``T_map_base`` of keyframe k; ``A(j)`` the
``gtsam.Pose3`` ``T_map_axis`` of pipe piece j (x along the pipe axis in the
direction of travel, origin on the axis, roll about x a gauge); ``R(j)`` the
radius of piece j in metres as a size-1 vector value (``np.array([r])``);
``C(0)`` the wheel odometry's calibration ``[scale, yaw, pitch]`` (size-3 vector);
``E(i)`` the axis point at the rim of pipe end i in the map, metres (size-3 vector).
"""

from __future__ import annotations

import gtsam

__all__ = ["A", "C", "E", "R", "X"]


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
