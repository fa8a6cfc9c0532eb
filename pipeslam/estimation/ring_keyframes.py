"""A ring keyframe from the frames it spans: one batch through the front end, points in one base frame.

The estimator collects raw ring frames over ``estimator.keyframe_distance_m``
of travel and hands them here once: the front end processes them as one
stack (:meth:`pipeslam.frontend.ring.RingFrontend.process_batch`), the
reflections are dropped, and every frame's points go into the base frame of
the keyframe's middle frame through the dead reckoning::

    p_kf = T_map_kf⁻¹ · T_map_base(t_f) · T_base_ring · p_ring

Each point's wall-normal noise ``σᵢ = σ_rc·|n̂ᵢ·gᵢ|`` (``gᵢ = ∂P/∂r_c`` in the
base frame) is taken along the wall normal of a guessed pipe axis (the last
fitted axis, :func:`pipeslam.factors.ring.ring_point_sigmas_rank1`).

The keyframe's cylinder fit needs far fewer points than the map: its
axis-line factor is limited by the frames' misregistration and the sigma
floors, not by the number of points (a fit's own σ shrinks as 1/√n, already
~10 µm at a thousand ring points against a 0.2 mm floor).  ``fit`` marks an
even subsample of at most ``frontend.ring.keyframe_fit_max_points`` wall
points (every k-th in frame and ring order, so every frame and angle stays
represented).  It is for a fit warm-started from the last one: a cold start
(RANSAC on point normals) needs the dense rings, i.e. all of ``wall``.

Where there is no last fit (the first keyframe, after a bend or a junction)
the rings themselves give the start: the middle frame's own wall fit
(:attr:`RingKeyframe.axis_start`, its axis line and radius in the keyframe's
base frame), refined on all wall points by
:func:`~pipeslam.frontend.ring_keyframe_fit.fit_ring_keyframe`
(:func:`start_fit`) — a few milliseconds instead of a RANSAC search.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

import gtsam
import numpy as np
from numpy.typing import NDArray

from pipeslam.cylinder import CylinderFit
from pipeslam.errors import InputError, PipeslamError
from pipeslam.factors.ring import ring_point_sigmas_rank1
from pipeslam.frontend.ring import RingBatch, RingFrontend
from pipeslam.frontend.ring_keyframe_fit import fit_ring_keyframe
from pipeslam.geometry import invert
from pipeslam.types import RingFrame

__all__ = ["RingKeyframe", "build_ring_keyframe", "start_fit"]

log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
PosesAt = Callable[[NDArray[np.int64]], FloatArray]

_SIGMA_FLOOR_M = 1e-6


@dataclass(frozen=True, slots=True)
class RingKeyframe:
    """``t_ns`` the middle kept frame's stamp; ``points_base`` (M, 3) m in that frame's base
    frame, reflections removed; ``sigma_m`` (M,) wall-normal noise; ``wall`` (M,) wall points
    (not inward stretches); ``fit`` (M,) the subsample of them for the keyframe's cylinder
    fit; ``n_frames`` frames that contributed; ``axis_start`` (point (3,), unit direction (3,),
    radius) of the middle frame's own wall fit in the keyframe's base frame; ``frame`` (M,) the
    index (0 … n_frames − 1) of the frame each point came from."""

    t_ns: int
    points_base: FloatArray
    sigma_m: FloatArray
    wall: NDArray[np.bool_]
    fit: NDArray[np.bool_]
    n_frames: int
    axis_start: tuple[FloatArray, FloatArray, float]
    frame: NDArray[np.int64]


def build_ring_keyframe(
    frontend: RingFrontend,
    frames: list[RingFrame],
    poses_at: PosesAt,
    T_base_axis_guess: gtsam.Pose3 | None,
) -> RingKeyframe | None:
    """The keyframe of ``frames`` (module docstring); None when no frame has usable points.

    Parameters
    ----------
    frontend : the mission's ring front end (its calibration, settings and reflection history).
    frames : the raw frames in time order.
    poses_at : dead reckoning ``T_map_base`` at given times, ``(K,) -> (K, 4, 4)``.
    T_base_axis_guess : the last fitted pipe axis frame in the base frame, or None
        (then base x through the base origin).
    """
    batch = frontend.process_batch(frames)
    if not len(batch):
        return None
    keep = batch.valid & ~batch.reflection  # (F, N)
    if not keep.any():
        return None
    T_base_ring = frontend.T_base_ring
    R_br, t_br = T_base_ring[:3, :3], T_base_ring[:3, 3]
    points_base = batch.points_ring[keep] @ R_br.T + t_br  # (M, 3) in each frame's base
    g_base = batch.gradient[keep] @ R_br.T
    sigma_rc = frontend.settings.sigma_rc_px
    try:
        sigma = ring_point_sigmas_rank1(
            points_base, g_base, sigma_rc, T_base_axis_guess, min_sigma_m=_SIGMA_FLOOR_M
        )
    except InputError:  # a point on the guessed axis: the guess is wrong, fall back to base x
        sigma = ring_point_sigmas_rank1(points_base, g_base, sigma_rc, min_sigma_m=_SIGMA_FLOOR_M)
    mid = len(batch) // 2
    t_kf = int(batch.t_ns[mid])
    T_map_frames = poses_at(batch.t_ns)  # (F, 4, 4); the keyframe is the middle frame's base
    # (F, 4, 4): each frame's ring frame in the keyframe's base frame
    T_kf_ring = invert(T_map_frames[mid]) @ T_map_frames @ T_base_ring
    # one (N, 3) × (3, 3) product per frame, then the kept points (NaN rows are dropped by `keep`)
    points_kf = (
        np.matmul(batch.points_ring, T_kf_ring[:, :3, :3].transpose(0, 2, 1))
        + T_kf_ring[:, None, :3, 3]
    )[keep]
    wall = batch.wall[keep]
    n_wall = int(wall.sum())
    stride = -(-n_wall // frontend.settings.keyframe_fit_max_points)  # ceil
    fit = wall.copy()
    fit[np.flatnonzero(wall)[np.arange(n_wall) % stride != 0]] = False
    return RingKeyframe(
        t_kf,
        points_kf,
        sigma,
        wall,
        fit,
        len(batch),
        _axis_start(batch, mid, T_base_ring),
        np.nonzero(keep)[0],
    )


def _axis_start(
    batch: RingBatch, mid: int, T_base_ring: FloatArray
) -> tuple[FloatArray, FloatArray, float]:
    """Frame ``mid``'s wall fit as (point, direction, radius) in its base frame (the keyframe's).

    The wall ``(a_y, a_z, τ_y, τ_z, R)`` has its axis through ``(0, a_y, a_z)`` along
    ``(1, tan τ_y, tan τ_z)`` in the ring frame.
    """
    a_y, a_z, tau_y, tau_z, radius = batch.walls[mid]
    d = np.array([1.0, np.tan(tau_y), np.tan(tau_z)])
    point = T_base_ring[:3, :3] @ np.array([0.0, a_y, a_z]) + T_base_ring[:3, 3]
    direction = T_base_ring[:3, :3] @ (d / np.linalg.norm(d))
    return point, direction, float(radius)


def start_fit(kf: RingKeyframe) -> CylinderFit | None:
    """A start for the keyframe's axis fit from its own rings (module docstring); None if it fails."""
    try:
        return fit_ring_keyframe(kf.points_base[kf.wall], kf.sigma_m[kf.wall], *kf.axis_start)
    except PipeslamError as err:
        log.debug("ring keyframe at %d ns: no start from its rings (%s)", kf.t_ns, err)
        return None
