"""Robust point-to-plane / point-to-cylinder ICP with an honest 6×6 information matrix.

The alignment is an iteratively reweighted Gauss–Newton written here
(:func:`_gauss_newton`), not open3d's ``registration_icp``: a pipe's cost is
flat along its axis and about it, and open3d's undamped solve slid the pose
decimetres along those directions from a perfect start; here a weak prior
towards the prediction (``prior_sigma_m``, ``prior_sigma_rad``, not part of the
reported information) keeps the unobserved directions where the prediction
put them.  Correspondences are nearest neighbours (scipy ``cKDTree``, built once
per registration) within ``max_correspondence_m`` among target points of the
source point's own label.  Target points that lie on a fitted cylinder are
measured against the cylinder itself (``r = ρ − R − dR_c``, one radius offset
``dR_c`` estimated per cylinder): the tangent plane at the nearest target
point tilts against the cylinder by the angle between the points about the
axis and fakes roll information, and a noisy target makes the cost ripple
along the axis.  kiss-icp's voxel map was not used: its registration is
point-to-point and returns neither correspondences nor a Hessian.

The information is computed here, not taken from open3d (whose
``get_information_matrix_from_point_clouds`` is point-to-point and hides a
pipe's degeneracy).  For the correspondences ``(p_i, q_i, n_i)`` at the
solution ``T = T_target_source`` (``p_i`` source point, ``q_i`` its nearest
target point within ``max_correspondence_m``, ``n_i`` the target normal) the
residual is ``r_i = n_iᵀ (T p_i − q_i)`` and, for a right perturbation
``T · Exp(δ)`` with ``δ = [ω, v]`` in GTSAM order ``[rx ry rz tx ty tz]``,

    J_i = n_iᵀ R [−[p_i]×, I] = [p_i × a_i, a_i],   a_i = Rᵀ n_i.

With the Tukey weights ``w_i`` of the final iteration, ``H = Σ w_i J_iᵀ J_i``.
The textbook information ``H / σ̂²`` assumes independent residuals; they are
not: source points that meet the same noisy target points, or the same
target normal estimated from one neighbourhood, share its error, and the
wall's small real deviations from the model are shared by whole patches.
On the lab mission the previous ``H / σ̂²`` (with PCA normals everywhere)
claimed 13–17 times too little error (NEES ≈ 600).  The covariance is
therefore the cluster-robust ("sandwich") estimate of the Gauss–Newton solution ``δ = −H⁻¹ Σ w_i J_iᵀ ε_i``: with the
target space cut into cubes of ``patch_m`` (patches ``g``, ``G`` of them),
each patch's score ``s_g = Σ_{i∈g} w_i J_iᵀ r_i`` and
``M = G/(G−1) · Σ_g s_g s_gᵀ``,

    Cov(δ) = H⁻¹ M H⁻¹,     information = H M⁻¹ H.

Errors correlated within a patch count once per patch, not once per point;
for independent residuals ``M → σ² H`` and the textbook ``H / σ²`` returns.
Two terms that the residuals cannot show are added to ``M``: the target
cylinders' own fit errors (``cylinder_covariances``, Censi's measurement
term ``B C Bᵀ``) and an offset shared by all point-to-plane residuals
(``plane_bias_rel``).  The radius offsets are marginalised (Schur
complement) from the information.  Measured (seeded Monte-Carlo,
``tests/frontend/test_lidar_consistency.py``; ``benchmarks/frontend_lidar.py``):
NEES mean 4–8 on a straight synthetic pipe for range noise 2–20 mm, 4–9 on
lab (3 seeds); at joints 3 (2 mm noise), 14–21 (5 mm; median 8–13, a few
pairs overconfident about the axial slide), 12 (20 mm).
Inside the pipeline one more error enters that no residual shows
(``prediction_covariance``, :func:`pipeslam.frontend.deskew.reference_covariance`):
a keyframe gathered from dead-reckoned frames is expressed in the frame of the
dead-reckoned pose at its time, so that pose's error against the frames'
(an IMU orientation sample's noise, vibration the encoder does not see, the
travel direction) moves the whole cloud and passes into the registered pose
whatever the point count; the two keyframes' are added to the covariance,
``Cov = H⁻¹ M H⁻¹ + Σ_k + Σ_{k−1}``.  Measured
(``benchmarks/registration_nees.py``, the mission's own dead reckoning as
prediction): NEES/6 mean 298 without it, 0.69 with it on lab seeds 50-51 (26
pairs), 0.56 on sewer seed 50 (3 m, 30 pairs); with the true motion as the
prediction 2.4 without it (lab seed 50).
Honest normals matter as much: a normal tilted by noise gives a straight
pipe's wall a spurious axial component, i.e. information along the axis the
wall does not hold.  :class:`LocalMap` therefore takes the normals of each
keyframe once, when it enters the map (the front end gives exact radial
normals of the keyframe's cylinder fit on wall points and PCA normals over
``normal_radius_m`` elsewhere).  Nothing is clipped: a straight pipe gives
near-zero eigenvalues along its axis and about it, and the factor graph
receives them as they are.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from pipeslam.errors import EstimationError, InputError
from pipeslam.frontend.icp_information import Registration, _information
from pipeslam.frontend.icp_terms import (
    _check_labels,
    _check_weight,
    _correspondences,
    _matches,
    _nearest,
    _normal_equations,
    _Surfaces,
    _Target,
)
from pipeslam.frontend.lidar_preprocess import voxel_downsample
from pipeslam.frontend.local_map import LocalMap, check_points, estimate_normals
from pipeslam.geometry import so3_exp, so3_log

__all__ = [
    "LocalMap",
    "Registration",
    "estimate_normals",
    "register",
    "register_coarse_to_fine",
    "voxel_downsample",
]

FloatArray = NDArray[np.float64]
_TUKEY_95 = 4.685  # Tukey biweight constant for 95 % efficiency, in residual sigmas
_SWING_STEPS = 2  # the iteration swings: this many steps in a row undid most of the one before
_RESEEK = 1e-3  # m / rad: smaller steps keep the nearest neighbours of the step before


def register(
    points_source: NDArray,
    points_target: NDArray,
    T_target_source_init: NDArray,
    *,
    normals_target: NDArray | None = None,
    max_correspondence_m: float,
    robust_kernel_m: float,
    max_iterations: int,
    normal_radius_m: float | None = None,
    patch_m: float | None = None,
    prior_sigma_m: float = 1.0,
    prior_sigma_rad: float = 1.0,
    cylinder_index: NDArray | None = None,
    cylinders: NDArray | None = None,
    labels_source: NDArray | None = None,
    labels_target: NDArray | None = None,
    plane_bias_rel: float = 0.0,
    cylinder_covariances: NDArray | None = None,
    tolerance_chi2: float = 0.0,
    prediction_covariance: NDArray | None = None,
) -> Registration:
    """Align ``points_source`` to ``points_target`` by robust point-to-plane ICP.

    Parameters
    ----------
    points_source, points_target : array-like, shape (N, 3) and (M, 3)
        Points in the source and target frames (metres).
    T_target_source_init : array-like, shape (4, 4)
        The prediction (encoder + IMU) the iteration starts from.
    normals_target : array-like, shape (M, 3), optional
        Target normals; estimated within ``normal_radius_m`` (default
        ``2 · max_correspondence_m``) when not given, and then target points
        whose normal is ill-posed are left out (:func:`estimate_normals`).
    max_correspondence_m, robust_kernel_m, max_iterations
        Nearest-neighbour gate, Tukey kernel width, iteration cap.
    tolerance_chi2 : float
        The iteration also stops once a step lowers the cost by less than
        this, in units of the residual variance (χ²; 0: only when no pose
        component of the step exceeds 1e-7).
    patch_m : float, optional
        Edge of the target-space cubes whose residuals are taken as one
        correlated cluster in the information (default ``2 · normal_radius``).
    prior_sigma_m, prior_sigma_rad : float
        1σ of the prior towards ``T_target_source_init`` that keeps the solve
        well-posed in unobserved directions (see :func:`_gauss_newton`); it is
        not part of the reported information.
    cylinder_index : array-like of int, shape (M,), optional
        For each target point the row of ``cylinders`` whose surface it lies
        on, −1 for none.  A correspondence with a cylinder point is measured
        from the cylinder itself (point-to-cylinder: the residual is the
        source point's radial distance ``ρ − R`` and ``n`` its own radial
        direction), not from the tangent plane at the target point: that plane
        tilts against the cylinder by the angle between the two points about
        the axis, which fakes information about the axis.
    cylinders : array-like, shape (K, 7), optional
        Rows ``[point_xyz, unit_direction_xyz, radius]`` in the target frame.
    cylinder_covariances : array-like, shape (K, 7, 7), optional
        Their covariances (e.g. from the cylinder fits): a cylinder's error
        moves every correspondence on it alike, so it enters the covariance
        as ``H⁻¹ B C Bᵀ H⁻¹`` with ``B = Σ w_i J_iᵀ ∂r_i/∂c`` (Censi's
        measurement term), ``∂r/∂P₀ = −n``, ``∂r/∂d = −s n`` (``s`` the axial
        coordinate); the radius part is left out (its offset is estimated).
    labels_source, labels_target : array-like of int, shape (N,) and (M,), optional
        Surface classes (e.g. fitted wall / other surface): a source point is
        matched only to target points of its own class.  At an edge (a wall
        point beside a joint's face) the nearest point of another surface
        gives a residual that is not zero at the true pose.
    plane_bias_rel : float
        1σ of an offset shared by all point-to-plane (off-cylinder)
        residuals, in units of their robust scale (1.4826 · MAD); added to the
        covariance, not estimated.  Which noisy points of a small feature (a
        joint's face) are labelled off the wall depends on the noise and on
        the viewpoint, so two keyframes see the feature shifted against each
        other by a fraction of the point noise, the same for all its points.

    Returns
    -------
    Registration
        The pose, its information (see the module docstring for the maths)
        and the diagnostics.  Raises :class:`EstimationError` when fewer than
        seven correspondences carry weight.
    prediction_covariance : array-like, shape (6, 6), optional
        Covariance of the source and target clouds' own frames against their
        points, in ``[rx ry rz tx ty tz]``: an error the residuals cannot show
        (a keyframe built with predicted poses is expressed in the frame of
        the predicted pose at its time, :func:`pipeslam.frontend.deskew.reference_covariance`);
        added to the covariance of the pose.
    """
    src = check_points(points_source, "points_source")
    tgt = check_points(points_target, "points_target")
    T_init = np.asarray(T_target_source_init, dtype=float)
    if T_init.shape != (4, 4):
        raise InputError(f"T_target_source_init: expected shape (4, 4), got {T_init.shape}")
    radius = normal_radius_m or 2.0 * max_correspondence_m
    if normals_target is None:
        normals, valid = estimate_normals(tgt, radius)
        if valid.sum() < 7:
            raise EstimationError(
                f"registration: only {int(valid.sum())} of {len(tgt)} target points have a "
                f"well-posed normal within {radius} m"
            )
        tgt, normals = tgt[valid], normals[valid]
        if cylinder_index is not None and np.shape(cylinder_index) == valid.shape:
            cylinder_index = np.asarray(cylinder_index)[valid]
    else:
        normals = check_points(normals_target, "normals_target")
        if normals.shape != tgt.shape:
            raise InputError(f"normals_target: expected shape {tgt.shape}, got {normals.shape}")
    if len(src) < 7 or len(tgt) < 7:
        raise EstimationError(
            f"registration needs at least 7 points, got {len(src)} source / {len(tgt)} target"
        )
    surfaces = _Surfaces.check(cylinder_index, cylinders, len(tgt), cylinder_covariances)
    extra = None
    if prediction_covariance is not None:
        extra = np.asarray(prediction_covariance, dtype=float)
        if extra.shape != (6, 6) or not np.all(np.isfinite(extra)):
            raise InputError(
                f"prediction_covariance: expected a finite (6, 6) matrix, got shape {extra.shape}"
            )

    sigmas = np.concatenate(
        [np.repeat([prior_sigma_rad, prior_sigma_m], 3), np.ones(len(surfaces.cylinders))]
    )
    prior = (robust_kernel_m / _TUKEY_95) ** 2 / sigmas**2  # radius offsets: 1 m
    lab_src = _check_labels(labels_source, len(src), "labels_source")
    lab_tgt = _check_labels(labels_target, len(points_target), "labels_target")
    if normals_target is None:
        lab_tgt = lab_tgt[valid]
    target = _Target.build(tgt, normals, surfaces, lab_tgt)
    T, dR = _gauss_newton(
        src,
        lab_src,
        target,
        T_init,
        prior,
        max_correspondence_m,
        robust_kernel_m,
        max_iterations,
        tolerance_chi2,
    )
    matches = _correspondences(src, lab_src, target, T, max_correspondence_m)
    return _information(
        matches,
        T,
        dR,
        len(src),
        robust_kernel_m,
        patch_m or 2.0 * radius,
        prior,
        plane_bias_rel,
        surfaces,
        extra,
    )


def _retract(T: FloatArray, delta: FloatArray) -> FloatArray:
    """``T · (Exp(ω), v)``: rotate by ``Exp(ω)`` on the right and move by ``R v``."""
    out = T.copy()
    out[:3, :3] = T[:3, :3] @ so3_exp(delta[:3])
    out[:3, 3] = T[:3, 3] + T[:3, :3] @ delta[3:]
    return out


def _gauss_newton(
    src: FloatArray,
    labels: NDArray[np.int64],
    target: _Target,
    T_init: FloatArray,
    prior: FloatArray,
    max_correspondence_m: float,
    robust_kernel_m: float,
    max_iterations: int,
    tolerance_chi2: float,
) -> tuple[FloatArray, FloatArray]:
    """Iteratively reweighted Gauss–Newton on the point-to-plane cost, nearest neighbours re-sought.

    Unknowns: the pose and one radius offset ``dR_c`` per target cylinder
    (keyframes' fitted radii differ by their noise, tenths of a millimetre;
    unmodelled, a radius mismatch shifts the pose across the pipe wherever
    the wall is seen unevenly around the clock).  Each step solves
    ``(H + P) Δ = −(g + P ξ)`` with ``ξ`` the current offset from ``T_init``
    (and from ``dR = 0``) and ``P = diag(prior)`` (6 + C,), a prior in the
    cost's units, ``(σ_r / σ_prior)²`` with ``σ_r = robust_kernel_m / 4.685``.
    Along a straight pipe's axis and about it the cost is flat but for a
    faint gradient (the gate's edge, the map's keyframes fitted to slightly
    different cylinders); an undamped or weakly damped solve lets that
    gradient carry the pose decimetres along the pipe.  With the prior the
    pose stays near the prediction there, while directions the scan observes
    (information orders of magnitude above the prior's) are left as they are.
    The iteration stops when no pose component of ``Δ`` exceeds 1e-7, when
    the step's predicted cost decrease ``−(g + P ξ)ᵀ Δ / σ̂²`` (``σ̂²`` the
    weighted residual variance) is below ``tolerance_chi2`` (the reweighted
    iteration converges linearly, each step about half the last on a pipe,
    so what is left is about as much again), or when ``_SWING_STEPS`` steps
    in a row undid most of the step before (``|Δ_k + Δ_{k−1}| < ½ |Δ_k|``):
    the correspondences or weights flip between two sets and the pose swings
    between two solutions that close apart.  After a step below ``_RESEEK``
    (0.1 mm, a hundredth of the map's point spacing) the nearest neighbours
    are kept (the cylinder projections are still recomputed): re-seeking
    them after such a move only flips a few matches on the boundary between
    two target points, which kept the pose wandering along a pipe's flat
    directions without settling.
    Returns the pose and the radius offsets.
    """
    T = T_init.copy()
    dR = np.zeros(len(prior) - 6)
    R0t, t0 = T_init[:3, :3].T, T_init[:3, 3]
    previous, swings = np.zeros(6), 0
    step = np.inf
    for _ in range(max_iterations):
        if step > _RESEEK:  # nearest neighbours again only after a move that can change them
            idx = _nearest(src, labels, target, T, max_correspondence_m)
        m = _matches(src, idx, target, T)
        r, w, _, H, g = _normal_equations(m, T, dR, robust_kernel_m)
        _check_weight(w, len(m.p))
        xi = np.concatenate([so3_log(R0t @ T[:3, :3]), R0t @ (T[:3, 3] - t0), dR])
        gradient = g + prior * xi
        delta: FloatArray = -np.linalg.solve(H + np.diag(prior), gradient).astype(np.float64)
        T, dR = _retract(T, delta[:6]), dR + delta[6:]
        step = float(np.abs(delta[:6]).max())
        sigma2 = max(float(np.sum(w * r**2) / (w.sum() - 6.0)), 1e-300)
        decrease = -float(gradient @ delta) / sigma2
        swings = swings + 1 if np.abs(delta[:6] + previous).max() < 0.5 * step else 0
        previous = delta[:6]
        if step < 1e-7 or decrease < tolerance_chi2 or swings >= _SWING_STEPS:
            break
    return T, dR


def register_coarse_to_fine(
    points_source: NDArray,
    points_target: NDArray,
    T_target_source_init: NDArray,
    *,
    voxels_m: Sequence[float],
    correspondence_factor: float = 2.0,
    kernel_factor: float = 1.5,
    max_iterations: int = 30,
) -> Registration:
    """Run :func:`register` at decreasing voxel sizes, each stage seeded by the last.

    Stage ``k`` downsamples both clouds to ``voxels_m[k]`` and gates
    correspondences at ``correspondence_factor · voxels_m[k]`` with a kernel of
    ``kernel_factor · voxels_m[k]``; the information is that of the last stage.
    """
    if not voxels_m:
        raise InputError("voxels_m: give at least one voxel size")

    def stage(voxel: float, T: NDArray) -> Registration:
        return register(
            voxel_downsample(points_source, voxel),
            voxel_downsample(points_target, voxel),
            T,
            max_correspondence_m=correspondence_factor * voxel,
            robust_kernel_m=kernel_factor * voxel,
            max_iterations=max_iterations,
            normal_radius_m=2.0 * correspondence_factor * voxel,
        )

    result = stage(voxels_m[0], np.asarray(T_target_source_init, dtype=float))
    for voxel in voxels_m[1:]:
        result = stage(voxel, result.T_target_source)
    return result
