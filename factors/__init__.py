"""Custom GTSAM factors of pipeslam, installed as ``pipeslam.factors``.

One module per factor; each has the error function with analytic Jacobians,
the maths and frames in its docstring, and a ``make_<name>_factor`` constructor.
Built-in GTSAM formulations sit next to the custom ones wherever they fit
(they cost no Python call per linearization).

Variables: ``X(k)`` ``T_map_base`` poses, ``A(j)`` ``T_map_axis`` pipe axis
frames, ``R(j)`` radii (size-1 vectors); see :mod:`pipeslam.factors.keys`.
"""

from ._common import FREE_SIGMA, Kernel
from .accel import make_accel_bias_prior, make_accel_gravity_factor
from .axial import make_axial_shift_factor
from .continuity import (
    BendGeometry,
    bend_geometry,
    joint_measurement,
    make_bend_factor,
    make_joint_between_factor,
    make_joint_factor,
)
from .cylinder import (
    AxisFit,
    axis_measurement,
    make_axis_fit_factors,
    make_axis_gauge_factor,
    make_axis_pose_gauge_factor,
    make_cylinder_factor,
)
from .encoder import make_encoder_between_factor, make_encoder_factor
from .icp import make_icp_factor, regularize_information
from .imu import (
    make_attitude_factor,
    make_gyro_factor,
    up_in_base_from_accel,
    up_in_base_from_orientation,
)
from .keys import A, G, R, X
from .ring import make_ring_factor, ring_point_sigmas

__all__ = [
    "FREE_SIGMA",
    "A",
    "AxisFit",
    "BendGeometry",
    "G",
    "Kernel",
    "R",
    "X",
    "axis_measurement",
    "bend_geometry",
    "joint_measurement",
    "make_accel_bias_prior",
    "make_accel_gravity_factor",
    "make_attitude_factor",
    "make_axial_shift_factor",
    "make_axis_fit_factors",
    "make_axis_gauge_factor",
    "make_axis_pose_gauge_factor",
    "make_bend_factor",
    "make_cylinder_factor",
    "make_encoder_between_factor",
    "make_encoder_factor",
    "make_gyro_factor",
    "make_icp_factor",
    "make_joint_between_factor",
    "make_joint_factor",
    "make_ring_factor",
    "regularize_information",
    "ring_point_sigmas",
    "up_in_base_from_accel",
    "up_in_base_from_orientation",
]
