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

With the Tukey weights ``w_i`` of the final iteration, ``H = Σ w_i J_iᵀ J_i``,
``σ̂² = Σ w_i r_i² / (Σ w_i − 6)`` and the information is ``H / σ̂²``.
Nothing is clipped: a straight pipe gives near-zero eigenvalues along its
axis and about it, and the factor graph receives them as they are.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import open3d as o3d
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from pipeslam.errors import EstimationError, InputError
from pipeslam.frontend.lidar_preprocess import voxel_downsample
from pipeslam.geometry import invert, transform_points

__all__ = ["LocalMap", "Registration", "estimate_normals", "register", "register_coarse_to_fine"]

FloatArray = NDArray[np.float64]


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
    ``gᵀ H⁻¹ g / σ̂² < 1``).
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


def _check_points(points: NDArray, name: str) -> FloatArray:
    arr = np.asarray(points, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InputError(f"{name}: expected shape (N, 3), got {arr.shape}")
    return arr


def estimate_normals(
    points: NDArray,
    radius_m: float,
    max_nn: int = 30,
    *,
    min_neighbors: int = 8,
    min_spread: float = 0.1,
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Unit surface normals (N, 3) from the covariance of up to ``max_nn`` neighbours within ``radius_m``.

    The normal is the eigenvector of the smallest eigenvalue ``λ₃`` of the
    neighbourhood covariance (``λ₁ ≥ λ₂ ≥ λ₃``).  ``valid`` (N,) is False where
    the normal is ill-posed: fewer than ``min_neighbors`` neighbours, or a
    line-like neighbourhood (``λ₂ < min_spread · λ₁``, as on the sparse far wall
    of a pipe, where the fitted plane may tilt by tens of degrees).  Such
    normals would add information along the pipe's axis that the wall does
    not hold, so :func:`register` leaves those target points out.
    """
    points = _check_points(points, "points")
    dist, idx = cKDTree(points).query(points, k=max_nn, distance_upper_bound=radius_m)
    found = np.isfinite(dist)
    count = found.sum(axis=1)
    weight = found[..., None].astype(float)
    neighbours = points[np.where(found, idx, 0)]
    mean = (neighbours * weight).sum(axis=1) / np.maximum(count, 1)[:, None]
    centred = (neighbours - mean[:, None]) * weight
    cov = np.einsum("nki,nkj->nij", centred, centred) / np.maximum(count, 1)[:, None, None]
    eigenvalues, eigenvectors = np.linalg.eigh(cov)  # ascending: λ₃, λ₂, λ₁
    valid = (count >= min_neighbors) & (eigenvalues[:, 1] >= min_spread * eigenvalues[:, 2])
    return eigenvectors[:, :, 0], valid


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
    if normals_target is None:
        radius = normal_radius_m or 2.0 * max_correspondence_m
        normals, valid = estimate_normals(tgt, radius)
        if valid.sum() < 7:
            raise EstimationError(
                f"registration: only {int(valid.sum())} of {len(tgt)} target points have a "
                f"well-posed normal within {radius} m"
            )
        tgt, normals = tgt[valid], normals[valid]
    else:
        normals = _check_points(normals_target, "normals_target")
        if normals.shape != tgt.shape:
            raise InputError(f"normals_target: expected shape {tgt.shape}, got {normals.shape}")
    if len(src) < 7 or len(tgt) < 7:
        raise EstimationError(
            f"registration needs at least 7 points, got {len(src)} source / {len(tgt)} target"
        )

    source_pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(src))
    target_pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(tgt))
    target_pcd.normals = o3d.utility.Vector3dVector(normals)
    reg = o3d.pipelines.registration
    result = reg.registration_icp(
        source_pcd,
        target_pcd,
        max_correspondence_m,
        T_init,
        reg.TransformationEstimationPointToPlane(reg.TukeyLoss(k=robust_kernel_m)),
        reg.ICPConvergenceCriteria(
            relative_fitness=1e-9, relative_rmse=1e-9, max_iteration=max_iterations
        ),
    )
    T = np.array(result.transformation)
    return _information(src, tgt, normals, T, cKDTree(tgt), max_correspondence_m, robust_kernel_m)


def _information(
    src: FloatArray,
    tgt: FloatArray,
    normals: FloatArray,
    T: FloatArray,
    tree: cKDTree,
    max_correspondence_m: float,
    robust_kernel_m: float,
) -> Registration:
    moved = transform_points(T, src)
    dist, idx = tree.query(moved, distance_upper_bound=max_correspondence_m)
    found = np.isfinite(dist)
    p, q, n = src[found], tgt[idx[found]], normals[idx[found]]
    r = np.einsum("ij,ij->i", n, moved[found] - q)
    w = np.clip(1.0 - (r / robust_kernel_m) ** 2, 0.0, None) ** 2
    if w.sum() <= 6.0:
        raise EstimationError(
            f"registration: only {int(found.sum())} correspondences within {max_correspondence_m} m "
            f"(weight {w.sum():.1f}), cannot estimate 6 degrees of freedom"
        )
    a = n @ T[:3, :3]  # rows a_i = Rᵀ n_i
    J = np.hstack([np.cross(p, a), a])
    H = (J * w[:, None]).T @ J
    g = (J * w[:, None]).T @ r
    sigma2 = float(np.sum(w * r**2) / (w.sum() - 6.0))
    if sigma2 <= 0.0:
        raise EstimationError(
            "registration: residuals are exactly zero, the information is unbounded"
        )
    information = H / sigma2
    eigenvalues, eigenvectors = np.linalg.eigh(information)
    decrement = float(g @ np.linalg.lstsq(H, g, rcond=None)[0]) / sigma2
    return Registration(
        T_target_source=T,
        information=information,
        eigenvalues=eigenvalues,
        eigenvectors=eigenvectors,
        rmse_m=float(np.sqrt(np.mean(r**2))),
        n_correspondences=int(found.sum()),
        fitness=float(found.mean()),
        converged=decrement < 1.0,
        residual_sigma_m=float(np.sqrt(sigma2)),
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


class LocalMap:
    """The wall points of the last ``max_keyframes`` keyframes, in the newest keyframe's frame.

    The caller supplies the relative pose of each new keyframe in the previous
    newest one (``T_prev_new``, e.g. from the registration); stored clouds are
    moved by ``inv(T_prev_new)`` so that :attr:`points` is always in the newest
    keyframe's base frame.  The union is voxelised to ``voxel_m``.
    """

    def __init__(self, *, voxel_m: float, max_keyframes: int) -> None:
        if max_keyframes < 1:
            raise InputError(f"max_keyframes must be at least 1, got {max_keyframes}")
        self.voxel_m = voxel_m
        self.max_keyframes = max_keyframes
        self._clouds: list[FloatArray] = []
        self._points: FloatArray = np.zeros((0, 3))

    def __len__(self) -> int:
        return len(self._clouds)

    @property
    def points(self) -> FloatArray:
        """(M, 3) voxelised wall points in the newest keyframe's frame."""
        return self._points

    def add_keyframe(self, points_new: NDArray, T_prev_new: NDArray | None = None) -> None:
        """Append a keyframe's points (its own frame) posed at ``T_prev_new`` in the previous newest."""
        points_new = _check_points(points_new, "points_new")
        if self._clouds:
            if T_prev_new is None:
                raise InputError(
                    "LocalMap.add_keyframe: T_prev_new is required once the map holds a keyframe"
                )
            T_new_prev = invert(np.asarray(T_prev_new, dtype=float))
            self._clouds = [transform_points(T_new_prev, c) for c in self._clouds]
        self._clouds.append(voxel_downsample(points_new, self.voxel_m))
        self._clouds = self._clouds[-self.max_keyframes :]
        self._points = voxel_downsample(np.vstack(self._clouds), self.voxel_m)
