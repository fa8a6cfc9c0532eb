"""Point-to-plane ICP with an honest 6×6 information matrix, and the local map it aligns to.

The alignment itself is open3d's ``registration_icp`` with
``TransformationEstimationPointToPlane`` and a Tukey robust kernel: it is a
compiled, multi-threaded Gauss-Newton on exactly the cost whose Hessian we
report, it takes an arbitrary target cloud (the local map below is a plain
voxelised cloud of the last few keyframes' wall points), and its kernel is
configurable.  kiss-icp's voxel map was not used for this: its registration is
point-to-point, and it returns neither correspondences nor a Hessian.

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
On the lab mission this made ``H / σ̂²`` claim 13–17 times too little error
(NEES ≈ 600).  The covariance is therefore the cluster-robust ("sandwich")
estimate of the Gauss–Newton solution ``δ = −H⁻¹ Σ w_i J_iᵀ ε_i``: with the
target space cut into cubes of ``patch_m`` (patches ``g``, ``G`` of them),
each patch's score ``s_g = Σ_{i∈g} w_i J_iᵀ r_i`` and
``M = G/(G−1) · Σ_g s_g s_gᵀ``,

    Cov(δ) = H⁻¹ M H⁻¹,     information = H M⁻¹ H.

Errors correlated within a patch count once per patch, not once per point;
for independent residuals ``M → σ² H`` and the textbook ``H / σ²`` returns.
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
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from pipeslam.errors import EstimationError, InputError
from pipeslam.frontend.lidar_preprocess import voxel_downsample
from pipeslam.frontend.local_map import LocalMap, estimate_normals
from pipeslam.geometry import so3_exp, so3_log, transform_points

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


@dataclass(frozen=True, slots=True)
class Registration:
    """The result of one point-to-plane ICP.

    ``T_target_source`` (4, 4) maps source points into the target frame;
    ``information`` (6, 6) in ``[rx ry rz tx ty tz]`` for ``T · Exp(δ)``;
    ``eigenvalues`` (6,) ascending and ``eigenvectors`` (6, 6) (column ``k``
    belongs to ``eigenvalues[k]``) of ``information``; ``rmse_m`` the
    point-to-plane RMS of the correspondences; ``fitness`` the share of source
    points with a correspondence; ``converged`` whether one more Gauss-Newton
    step would lower the cost by less than one unit of χ² (Newton decrement
    ``gᵀ (H + P)⁻¹ g / σ̂² < 1``, ``P`` the solve's prior); ``n_patches`` the independent patches the
    information was counted over; ``residual_mad_m`` the robust residual
    scale ``1.4826 · median |r_i|`` over all correspondences, free of the
    kernel (``residual_sigma_m`` is weighted by it, and shrinks with it).
    """

    T_target_source: FloatArray
    information: FloatArray
    eigenvalues: FloatArray
    eigenvectors: FloatArray
    rmse_m: float
    n_correspondences: int
    fitness: float
    converged: bool
    residual_sigma_m: float
    n_patches: int = 0
    residual_mad_m: float = 0.0


def _check_points(points: NDArray, name: str) -> FloatArray:
    arr = np.asarray(points, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InputError(f"{name}: expected shape (N, 3), got {arr.shape}")
    return arr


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
    """
    src = _check_points(points_source, "points_source")
    tgt = _check_points(points_target, "points_target")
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
        normals = _check_points(normals_target, "normals_target")
        if normals.shape != tgt.shape:
            raise InputError(f"normals_target: expected shape {tgt.shape}, got {normals.shape}")
    if len(src) < 7 or len(tgt) < 7:
        raise EstimationError(
            f"registration needs at least 7 points, got {len(src)} source / {len(tgt)} target"
        )
    surfaces = _Surfaces.check(cylinder_index, cylinders, len(tgt), cylinder_covariances)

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
        src, lab_src, target, T_init, prior, max_correspondence_m, robust_kernel_m, max_iterations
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
    )


@dataclass(frozen=True, slots=True)
class _Surfaces:
    """Target points on cylinders: ``index`` (M,) row of ``cylinders`` (K, 7) or −1."""

    index: NDArray[np.int64]
    cylinders: FloatArray
    covariances: FloatArray

    @staticmethod
    def check(
        index: NDArray | None,
        cylinders: NDArray | None,
        n_target: int,
        covariances: NDArray | None = None,
    ) -> _Surfaces:
        if index is None or cylinders is None:
            return _Surfaces(
                np.full(n_target, -1, dtype=np.int64), np.zeros((0, 7)), np.zeros((0, 7, 7))
            )
        idx = np.asarray(index, dtype=np.int64)
        cyl = np.asarray(cylinders, dtype=float)
        if idx.shape != (n_target,):
            raise InputError(f"cylinder_index: expected shape ({n_target},), got {idx.shape}")
        if cyl.ndim != 2 or cyl.shape[1] != 7:
            raise InputError(f"cylinders: expected shape (K, 7), got {cyl.shape}")
        if idx.size and (idx.max() >= len(cyl) or idx.min() < -1):
            raise InputError(f"cylinder_index: values must lie in [-1, {len(cyl) - 1}]")
        cov = np.zeros((len(cyl), 7, 7)) if covariances is None else np.asarray(covariances)
        if cov.shape != (len(cyl), 7, 7):
            raise InputError(
                f"cylinder_covariances: expected shape ({len(cyl)}, 7, 7), got {cov.shape}"
            )
        return _Surfaces(idx, cyl, cov)


@dataclass(frozen=True, slots=True)
class _Target:
    """Target points, normals, cylinders, and one KD-tree per label (with the rows it holds)."""

    points: FloatArray
    normals: FloatArray
    surfaces: _Surfaces
    trees: dict[int, tuple[cKDTree, NDArray[np.int64]]]

    @staticmethod
    def build(
        points: FloatArray, normals: FloatArray, surfaces: _Surfaces, labels: NDArray[np.int64]
    ) -> _Target:
        trees = {}
        for label in np.unique(labels):
            rows = np.flatnonzero(labels == label)
            trees[int(label)] = (cKDTree(points[rows]), rows)
        return _Target(points, normals, surfaces, trees)


def _check_labels(labels: NDArray | None, n: int, name: str) -> NDArray[np.int64]:
    if labels is None:
        return np.zeros(n, dtype=np.int64)
    out = np.asarray(labels, dtype=np.int64)
    if out.shape != (n,):
        raise InputError(f"{name}: expected shape ({n},), got {out.shape}")
    return out


@dataclass(frozen=True, slots=True)
class _Matches:
    """Correspondences: source ``p`` (K, 3), target point ``q`` and normal ``n`` (K, 3), ``cylinder`` (K,)."""

    p: FloatArray
    q: FloatArray
    n: FloatArray
    cylinder: NDArray[np.int64]


def _correspondences(
    src: FloatArray,
    labels: NDArray[np.int64],
    target: _Target,
    T: FloatArray,
    max_correspondence_m: float,
) -> _Matches:
    """Source points with their target point and normal within the gate.

    The target point and normal are the nearest target point's, or for a
    point on a cylinder the moved source point's projection on that cylinder
    (at its fitted radius) and its radial direction.
    """
    moved = transform_points(T, src)
    idx = np.full(len(src), -1)
    for label, (tree, rows) in target.trees.items():
        mine = np.flatnonzero(labels == label)
        dist, near = tree.query(moved[mine], distance_upper_bound=max_correspondence_m)
        ok = np.isfinite(dist)
        idx[mine[ok]] = rows[near[ok]]
    found = idx >= 0
    if found.sum() < 7:
        raise EstimationError(
            f"registration: only {int(found.sum())} correspondences within "
            f"{max_correspondence_m} m, cannot estimate 6 degrees of freedom"
        )
    idx = idx[found]
    q, n = target.points[idx], target.normals[idx]
    cyl = target.surfaces.index[idx]
    on = cyl >= 0
    if on.any():
        c = target.surfaces.cylinders[cyl[on]]
        rel = moved[found][on] - c[:, :3]
        axial = np.einsum("ij,ij->i", rel, c[:, 3:6])
        radial = rel - axial[:, None] * c[:, 3:6]
        radial /= np.maximum(np.linalg.norm(radial, axis=1, keepdims=True), 1e-12)
        q, n = q.copy(), n.copy()
        q[on] = c[:, :3] + axial[:, None] * c[:, 3:6] + c[:, 6:7] * radial
        n[on] = radial
    return _Matches(src[found], q, n, cyl)


def _normal_equations(
    m: _Matches, T: FloatArray, dR: FloatArray, robust_kernel_m: float
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """Residuals r, Tukey weights w, Jacobian J (K, 6 + C), ``H = JᵀWJ`` and ``g = JᵀWr``.

    Parameters: the pose perturbation ``δ`` (6) and the radius offsets ``dR``
    (C,) of the target cylinders; ``r_i = n_iᵀ (T p_i − q_i) − dR_c`` for a
    point on cylinder ``c``, whose Jacobian column is −1.
    """
    on = m.cylinder >= 0
    r = np.einsum("ij,ij->i", m.n, transform_points(T, m.p) - m.q)
    r[on] -= dR[m.cylinder[on]]
    w = np.clip(1.0 - (r / robust_kernel_m) ** 2, 0.0, None) ** 2
    a = m.n @ T[:3, :3]  # rows a_i = Rᵀ n_i
    E = np.zeros((len(r), len(dR)))
    E[np.flatnonzero(on), m.cylinder[on]] = -1.0
    J = np.hstack([np.cross(m.p, a), a, E])
    Jw = J * w[:, None]
    return r, w, J, Jw.T @ J, Jw.T @ r


def _retract(T: FloatArray, delta: FloatArray) -> FloatArray:
    """``T · (Exp(ω), v)``: rotate by ``Exp(ω)`` on the right and move by ``R v``."""
    out = T.copy()
    out[:3, :3] = T[:3, :3] @ so3_exp(delta[:3])
    out[:3, 3] = T[:3, 3] + T[:3, :3] @ delta[3:]
    return out


def _check_weight(w: FloatArray, n_correspondences: int) -> None:
    if w.sum() <= 6.0:
        raise EstimationError(
            f"registration: only {n_correspondences} correspondences within the gate "
            f"(weight {w.sum():.1f}), cannot estimate 6 degrees of freedom"
        )


def _gauss_newton(
    src: FloatArray,
    labels: NDArray[np.int64],
    target: _Target,
    T_init: FloatArray,
    prior: FloatArray,
    max_correspondence_m: float,
    robust_kernel_m: float,
    max_iterations: int,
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
    Returns the pose and the radius offsets.
    """
    T = T_init.copy()
    dR = np.zeros(len(prior) - 6)
    R0t, t0 = T_init[:3, :3].T, T_init[:3, 3]
    for _ in range(max_iterations):
        m = _correspondences(src, labels, target, T, max_correspondence_m)
        _, w, _, H, g = _normal_equations(m, T, dR, robust_kernel_m)
        _check_weight(w, len(m.p))
        xi = np.concatenate([so3_log(R0t @ T[:3, :3]), R0t @ (T[:3, 3] - t0), dR])
        delta = -np.linalg.solve(H + np.diag(prior), g + prior * xi)
        T, dR = _retract(T, delta[:6]), dR + delta[6:]
        if np.abs(delta).max() < 1e-7:
            break
    return T, dR


def _patch_scores(q: FloatArray, scores: FloatArray, patch_m: float) -> FloatArray:
    """Sum of the rows of ``scores`` (K, P) per cube of edge ``patch_m`` holding ``q`` (K, 3)."""
    keys = np.floor(q / patch_m).astype(np.int64)
    keys -= keys.min(axis=0)
    extent = keys.max(axis=0) + 1
    linear = (keys[:, 0] * extent[1] + keys[:, 1]) * extent[2] + keys[:, 2]
    _, inverse = np.unique(linear, return_inverse=True)
    inverse = inverse.ravel()
    n_patches = int(inverse.max()) + 1
    return np.stack(
        [np.bincount(inverse, scores[:, k], n_patches) for k in range(scores.shape[1])], axis=1
    )


def _cylinder_term(
    m: _Matches,
    T: FloatArray,
    J: FloatArray,
    w: FloatArray,
    surfaces: _Surfaces,
    seen: NDArray[np.bool_],
) -> FloatArray:
    """``Σ_c B_c C_c B_cᵀ``: the target cylinders' own errors in score space (P, P)."""
    out = np.zeros((J.shape[1], J.shape[1]))
    moved = transform_points(T, m.p)
    for c in np.flatnonzero(seen[6:]):
        on = (m.cylinder == c) & (w > 0)
        cov = surfaces.covariances[c]
        if not on.any() or not np.any(cov):
            continue
        axis_point, d = surfaces.cylinders[c, :3], surfaces.cylinders[c, 3:6]
        s = (moved[on] - axis_point) @ d
        dr = np.hstack([-m.n[on], -s[:, None] * m.n[on]])  # ∂r/∂[P₀, d]
        B = (J[on] * w[on, None]).T @ dr
        out += B @ cov[:6, :6] @ B.T
    return out


def _information(
    m: _Matches,
    T: FloatArray,
    dR: FloatArray,
    n_source: int,
    robust_kernel_m: float,
    patch_m: float,
    prior: FloatArray,
    plane_bias_rel: float,
    surfaces: _Surfaces,
) -> Registration:
    """The registration at ``T``: sandwich information of the pose, radius offsets marginalised."""
    r, w, J, H, g = _normal_equations(m, T, dR, robust_kernel_m)
    _check_weight(w, len(m.p))
    sigma2 = float(np.sum(w * r**2) / (w.sum() - 6.0))
    if sigma2 <= 0.0:
        raise EstimationError(
            "registration: residuals are exactly zero, the information is unbounded"
        )
    seen = np.concatenate([np.ones(6, bool), np.diag(H)[6:] > 0])  # cylinders met
    H, g, prior, J = H[np.ix_(seen, seen)], g[seen], prior[seen], J[:, seen]
    used = w > 0
    s_g = _patch_scores(m.q[used], J[used] * (w * r)[used, None], patch_m)
    n_patches = len(s_g)
    if n_patches <= len(H):
        raise EstimationError(
            f"registration: the correspondences fall in only {n_patches} patches of "
            f"{patch_m} m, too few to estimate their correlation"
        )
    M = (n_patches / (n_patches - 1.0)) * (s_g.T @ s_g)
    plane = used & (m.cylinder < 0)
    if plane_bias_rel > 0.0 and plane.any():  # a shared offset b of the plane residuals
        sigma_b = plane_bias_rel * 1.4826 * float(np.median(np.abs(r[plane])))
        B = (J[plane] * w[plane, None]).sum(axis=0)  # score per unit b
        M = M + sigma_b**2 * np.outer(B, B)
    M = M + _cylinder_term(m, T, J[:, : len(H)], w, surfaces, seen)
    full = H @ np.linalg.solve(M, H)
    # marginal information of the pose: Schur complement of the radius offsets
    information = full[:6, :6] - full[:6, 6:] @ np.linalg.solve(full[6:, 6:], full[6:, :6])
    information = 0.5 * (information + information.T)
    eigenvalues, eigenvectors = np.linalg.eigh(information)
    step = np.linalg.solve(H + np.diag(prior), g)  # the step the iteration would take next
    decrement = float(g @ step) / sigma2
    return Registration(
        T_target_source=T,
        information=information,
        eigenvalues=eigenvalues,
        eigenvectors=eigenvectors,
        rmse_m=float(np.sqrt(np.mean(r**2))),
        n_correspondences=len(m.p),
        fitness=len(m.p) / n_source,
        converged=decrement < 1.0,
        residual_sigma_m=float(np.sqrt(sigma2)),
        n_patches=n_patches,
        residual_mad_m=float(1.4826 * np.median(np.abs(r))),
    )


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
