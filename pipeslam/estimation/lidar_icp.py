"""The LiDAR front end's registration as a factor between consecutive keyframes.

The front end (:mod:`pipeslam.frontend.lidar`) registers every keyframe
against its own local map and returns ``T_prev_curr`` (base ``k`` in base
``k-1``) with a 6×6 information ``Λ`` in GTSAM's tangent order
``[rx ry rz tx ty tz]`` for a right perturbation ``T·Exp(δ)``: exactly the
measurement and noise of a ``BetweenFactorPose3(X(k-1), X(k))``
(:func:`pipeslam.factors.icp.make_icp_factor`).  Two things are done to it
here before it enters the graph:

* **no double count of the wall** (``blind_only``): where the previous
  keyframe's axis fit is in the graph, only the ICP's marginal information about the
  slide along the axis is kept
  (:func:`pipeslam.factors.icp_blind.cylinder_blind_information`); the axis
  factors hold the four directions across it from the same wall points, the
  IMU the roll;
* **an axial check against the encoder**: with ``d`` the pipe axis in base
  ``k-1`` (base x without a fit), ``t`` the registered translation, ``m`` the
  dead-reckoned one and ``s`` the current encoder scale,

      z = d·(t − s·m) / √(σ_icp² + σ_enc²),

  (``σ_icp`` the registration's marginal σ of the axial slide, infinite where it
  holds nothing; :func:`pipeslam.factors.icp_blind.blind_marginal_information`)
  and over the last ``check_keyframes`` registrations the robust scale
  ``c = max(1, 1.4826·median|z|)``.  The information is multiplied by
  ``information_scale / (n · c² · (1 + (z / (3c))²))``, ``n`` the keyframes
  of the front end's local map: each keyframe is registered against the same
  few predecessors, so consecutive registrations share their errors (measured
  on sewer-32: after a standstill, 20 registrations in a row read the axial
  step 2–16 mm short, and counted as independent they pulled the encoder
  scale 2.5 % the wrong way), and as with the IMU's attitude factor one σ is
  spread over the stretch instead of averaging them as independent.  A front end whose axial
  information is overconfident (a featureless pipe lets ICP slide) shows
  ``c`` well above 1 and loses weight as a whole, and one registration far
  outside the recent agreement (a slide, or a wheel slip the ICP is right
  about) gets the Cauchy weight of its own ``z``: a rare encoder slip
  against reliable registrations still loses to the registrations.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import gtsam
import numpy as np
from numpy.typing import NDArray

from pipeslam.errors import EstimationError
from pipeslam.factors.icp import make_icp_factor
from pipeslam.factors.icp_blind import (
    axial_information,
    blind_marginal_information,
    cylinder_blind_information,
)
from pipeslam.frontend.icp_information import Registration
from pipeslam.geometry import invert, transform_points

__all__ = ["IcpCheck", "IcpFactor"]

FloatArray = NDArray[np.float64]
_CHECK_WIDTH = 3.0  # Cauchy width of the ICP-encoder axial check, in robust sigmas


@dataclass(frozen=True, slots=True)
class IcpFactor:
    """One registration as it enters the graph.

    ``factor`` the between factor on ``X(k-1), X(k)``; ``z`` its axial
    disagreement with the encoder in combined sigmas; ``weight`` the factor
    applied to the front end's information; ``slid`` True when ``|z|`` is
    beyond the check's width (the registration should not seed the pose).
    """

    factor: gtsam.BetweenFactorPose3
    z: float
    weight: float
    slid: bool


class IcpCheck:
    """Turns the front end's registrations into ICP factors (see the module docstring).

    Parameters
    ----------
    information_scale : float
        Share of the front end's information trusted (0, 1].
    check_keyframes : int
        Registrations over which the robust scale of ``z`` is taken.
    blind_only : bool
        Keep only the marginal axial information where the previous axis is fitted.
    correlated_keyframes : int
        Consecutive registrations whose errors are correlated (the front end's
        local map of that many keyframes is the target of each): each one's
        information is divided by this count, so a stretch of them counts as one.
    """

    def __init__(
        self, information_scale: float, check_keyframes: int, blind_only: bool, correlated_keyframes: int = 1
    ) -> None:
        if correlated_keyframes < 1:
            raise EstimationError(f"correlated_keyframes must be >= 1, got {correlated_keyframes}")
        self._scale = information_scale / correlated_keyframes
        self._blind_only = blind_only
        self._z: deque[float] = deque(maxlen=check_keyframes)

    def factor(
        self,
        key_prev: int,
        key_curr: int,
        registration: Registration,
        t_prev_curr_pred: FloatArray,
        sigma_along_m: float,
        encoder_scale: float,
        axis_prev: tuple[FloatArray, FloatArray] | None,
        wall_in_graph: bool = True,
    ) -> IcpFactor:
        """The ICP factor of one registration.

        Parameters
        ----------
        key_prev, key_curr : int
            Keys of ``T_map_base`` at keyframes ``k-1`` and ``k``.
        registration : Registration
            The front end's ``T_target_source`` = ``T_prev_curr`` (4, 4) and information (6, 6).
        t_prev_curr_pred : ndarray, shape (3,)
            Dead-reckoned translation of base ``k`` in base ``k-1`` (m), before the scale.
        sigma_along_m : float
            The encoder's along-track σ for this step (m).
        encoder_scale : float
            The current estimate of the encoder scale ``s``.
        axis_prev : (direction, point) or None
            The previous keyframe's fitted axis in base ``k-1``: unit direction and a point (m).
        wall_in_graph : bool
            Whether that fit entered the graph as an axis factor.  A fit held
            back (the first of a new direction, waiting for the next to confirm
            a new piece; one straddling a deflected joint never is) leaves the
            wall to the ICP: dropping the ICP's across-axis information there too
            left the base free to slide sideways between pieces.
        """
        T = registration.T_target_source
        T_curr_prev = invert(T)
        d_prev, p_prev = (
            (np.array([1.0, 0.0, 0.0]), np.zeros(3)) if axis_prev is None else axis_prev
        )
        d_curr = T_curr_prev[:3, :3] @ d_prev
        p_curr = transform_points(T_curr_prev, p_prev[None, :])[0]
        information = registration.information
        blind = blind_marginal_information(information, d_curr, p_curr)
        info_axial = axial_information(blind)
        var_icp = 1.0 / info_axial if info_axial > 0.0 else np.inf
        gap = float(d_prev @ (T[:3, 3] - encoder_scale * t_prev_curr_pred))
        z = gap / np.sqrt(var_icp + sigma_along_m**2)
        self._z.append(z)
        inflation = max(1.0, 1.4826 * float(np.median(np.abs(self._z))))
        if self._blind_only and axis_prev is not None and wall_in_graph:
            information = cylinder_blind_information(information, d_curr, p_curr)
        u = z / (_CHECK_WIDTH * inflation)
        weight = self._scale / (inflation**2 * (1.0 + u**2))
        factor = make_icp_factor(key_prev, key_curr, T, information * weight)
        return IcpFactor(factor, z, weight, abs(u) > 1.0)
