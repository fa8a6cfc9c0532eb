"""The local map a keyframe is registered against: recent keyframes' points, normals and cylinders.

Points are kept in the newest keyframe's base frame.  Each keyframe enters
with its surface description fixed once: unit normals (given, e.g. the radial
directions of its cylinder fit, or estimated by PCA within its own cloud),
and optionally the fitted cylinder its wall points lie on, so that
:func:`pipeslam.frontend.registration.register` can measure wall
correspondences point-to-cylinder.  When a newer keyframe arrives, the older
clouds, normals and cylinders are moved by ``inv(T_prev_new)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from pipeslam.errors import InputError
from pipeslam.frontend.lidar_points import transform
from pipeslam.geometry import invert

__all__ = ["LocalMap", "check_points", "estimate_normals", "first_per_voxel"]

FloatArray = NDArray[np.float64]


def check_points(points: NDArray, name: str) -> FloatArray:
    """Points as a float (N, 3) array; ``InputError`` naming ``name`` and the shape otherwise."""
    arr = np.asarray(points, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InputError(f"{name}: expected shape (N, 3), got {arr.shape}")
    return arr


def estimate_normals(
    points: NDArray,
    radius_m: float,
    max_nn: int = 30,
    *,
    at: NDArray[np.bool_] | None = None,
    min_neighbors: int = 8,
    min_spread: float = 0.1,
    max_thickness: float = 1.0,
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Unit surface normals from the covariance of up to ``max_nn`` neighbours within ``radius_m``.

    The normal is the eigenvector of the smallest eigenvalue ``λ₃`` of the
    neighbourhood covariance (``λ₁ ≥ λ₂ ≥ λ₃``).  ``valid`` is False where
    the normal is ill-posed: fewer than ``min_neighbors`` neighbours, or a
    line-like neighbourhood (``λ₂ < min_spread · λ₁``, as on the sparse far wall
    of a pipe, where the fitted plane may tilt by tens of degrees).  Such
    normals would add information along the pipe's axis that the wall does
    not hold, so :func:`register` leaves those target points out.
    ``max_thickness`` < 1 also requires ``λ₃ ≤ max_thickness · λ₂``: the
    neighbourhood is clearly thinner across the normal than along the
    surface.  A narrow strip (a joint's face, a ring a few centimetres tall)
    passes that test while failing the spread test, and its normal is sound;
    a line or a blob fails it.  Both
    results have one row per point of ``points`` (N,), or per True of ``at``
    (N,) bool when given (neighbours are still sought among all points).
    """
    points = check_points(points, "points")
    query = points if at is None else points[np.asarray(at, dtype=bool)]
    if len(query) == 0:
        return np.zeros((0, 3)), np.zeros(0, dtype=bool)
    dist, idx = cKDTree(points).query(query, k=max_nn, distance_upper_bound=radius_m)
    found = np.isfinite(dist)
    count = found.sum(axis=1)
    weight = found[..., None].astype(float)
    neighbours = points[np.where(found, idx, 0)]
    mean = (neighbours * weight).sum(axis=1) / np.maximum(count, 1)[:, None]
    centred = (neighbours - mean[:, None]) * weight
    cov = np.einsum("nki,nkj->nij", centred, centred) / np.maximum(count, 1)[:, None, None]
    eigenvalues, eigenvectors = np.linalg.eigh(cov)  # ascending: λ₃, λ₂, λ₁
    valid = (
        (count >= min_neighbors)
        & (eigenvalues[:, 1] >= min_spread * eigenvalues[:, 2])
        & (eigenvalues[:, 0] <= max_thickness * eigenvalues[:, 1])
    )
    return eigenvectors[:, :, 0], valid


class LocalMap:
    """The points of the last ``max_keyframes`` keyframes, in the newest keyframe's frame.

    The caller supplies the relative pose of each new keyframe in the previous
    newest one (``T_prev_new``, e.g. from the registration).  Each cloud is
    voxelised to ``voxel_m`` (one point kept per voxel; in the union a voxel
    keeps the point of the newest keyframe that holds it).  A keyframe's
    normals are fixed once: given by the caller, or estimated by PCA within its
    own cloud over ``normal_radius_m`` the first time :attr:`normals` is asked
    for.  A keyframe may also bring the cylinder ``[point, direction, radius]``
    (7,) its points ``on_cylinder`` lie on, with the 7×7 covariance of those
    parameters (:attr:`cylinder_index`, :attr:`cylinders`,
    :attr:`cylinder_covariances`).
    """

    def __init__(
        self, *, voxel_m: float, max_keyframes: int, normal_radius_m: float = 0.05
    ) -> None:
        if max_keyframes < 1:
            raise InputError(f"max_keyframes must be at least 1, got {max_keyframes}")
        self.voxel_m = voxel_m
        self.max_keyframes = max_keyframes
        self.normal_radius_m = normal_radius_m
        self._clouds: list[_Cloud] = []
        self._keep: NDArray[np.int64] = np.zeros(0, dtype=np.int64)
        self._points: FloatArray = np.zeros((0, 3))

    def __len__(self) -> int:
        return len(self._clouds)

    @property
    def points(self) -> FloatArray:
        """(M, 3) voxelised points in the newest keyframe's frame."""
        return self._points

    @property
    def normals(self) -> FloatArray:
        """(M, 3) unit normals of :attr:`points`, same frame; zero rows where ill-posed."""
        return np.vstack([c.normals_newest(self.normal_radius_m) for c in self._clouds[::-1]])[
            self._keep
        ]

    @property
    def cylinder_index(self) -> NDArray[np.int64]:
        """(M,) row of :attr:`cylinders` each point lies on, −1 for none."""
        rows, index = 0, []
        for cloud in self._clouds[::-1]:
            if cloud.cylinder is None:
                index.append(np.full(len(cloud.points), -1))
            else:
                index.append(np.where(cloud.on_cylinder, rows, -1))
                rows += 1
        return np.concatenate(index).astype(np.int64)[self._keep]

    @property
    def cylinders(self) -> FloatArray:
        """(K, 7) cylinders ``[point_xyz, unit_direction_xyz, radius]`` in the newest frame."""
        rows = [c.cylinder_newest() for c in self._clouds[::-1] if c.cylinder is not None]
        return np.array(rows).reshape(-1, 7)

    @property
    def cylinder_covariances(self) -> FloatArray:
        """(K, 7, 7) covariances of :attr:`cylinders` (zero where none was given), newest frame."""
        rows = [c.covariance_newest() for c in self._clouds[::-1] if c.cylinder is not None]
        return np.array(rows).reshape(-1, 7, 7)

    def add_keyframe(
        self,
        points_new: NDArray,
        T_prev_new: NDArray | None = None,
        normals_new: NDArray | None = None,
        *,
        cylinder: NDArray | None = None,
        on_cylinder: NDArray | None = None,
        cylinder_covariance: NDArray | None = None,
    ) -> None:
        """Append a keyframe's points (its own frame) posed at ``T_prev_new`` in the previous newest.

        ``normals_new`` (N, 3) unit normals in the same frame, zero rows where
        none is known; estimated once when not given.  ``cylinder`` (7,) and
        ``on_cylinder`` (N,) bool: the keyframe's fitted cylinder in its frame
        and the points on it; ``cylinder_covariance`` (7, 7) its covariance.
        """
        points_new = check_points(points_new, "points_new")
        n = len(points_new)
        if normals_new is not None:
            normals_new = check_points(normals_new, "normals_new")
            if normals_new.shape != points_new.shape:
                raise InputError(
                    f"normals_new: expected shape {points_new.shape}, got {normals_new.shape}"
                )
        on = np.zeros(n, dtype=bool) if on_cylinder is None else np.asarray(on_cylinder, bool)
        if on.shape != (n,):
            raise InputError(f"on_cylinder: expected shape ({n},), got {on.shape}")
        cyl = None if cylinder is None else np.asarray(cylinder, dtype=float)
        if cyl is not None and cyl.shape != (7,):
            raise InputError(f"cylinder: expected shape (7,), got {cyl.shape}")
        cov = np.zeros((7, 7)) if cylinder_covariance is None else np.asarray(cylinder_covariance)
        if cov.shape != (7, 7):
            raise InputError(f"cylinder_covariance: expected shape (7, 7), got {cov.shape}")
        if self._clouds:
            if T_prev_new is None:
                raise InputError(
                    "LocalMap.add_keyframe: T_prev_new is required once the map holds a keyframe"
                )
            T_new_prev = invert(np.asarray(T_prev_new, dtype=float))
            for cloud in self._clouds:
                cloud.move(T_new_prev)
        keep = first_per_voxel(points_new, self.voxel_m)
        self._clouds.append(
            _Cloud(
                points_new[keep],
                None if normals_new is None else normals_new[keep],
                on[keep],
                cyl,
                cov,
            )
        )
        self._clouds = self._clouds[-self.max_keyframes :]
        union = np.vstack([c.points for c in self._clouds[::-1]])  # newest first
        self._keep = first_per_voxel(union, self.voxel_m)
        self._points = union[self._keep]


class _Cloud:
    """One keyframe's points (newest frame), its own normals and cylinder, and its pose."""

    def __init__(
        self,
        points: FloatArray,
        normals: FloatArray | None,
        on_cylinder: NDArray[np.bool_],
        cylinder: FloatArray | None,
        covariance: FloatArray,
    ) -> None:
        self.points = points
        self.normals = normals  # in the cloud's own frame
        self.on_cylinder = on_cylinder
        self.cylinder = cylinder  # in the cloud's own frame
        self.covariance = covariance
        self.T_newest_own = np.eye(4)

    def move(self, T_new_old: FloatArray) -> None:
        self.points = transform(T_new_old, self.points)
        self.T_newest_own = T_new_old @ self.T_newest_own

    def normals_newest(self, radius_m: float) -> FloatArray:
        if self.normals is None:
            own = transform(invert(self.T_newest_own), self.points)
            estimated, valid = estimate_normals(own, radius_m)
            self.normals = np.where(valid[:, None], estimated, 0.0)
        return self.normals @ self.T_newest_own[:3, :3].T

    def covariance_newest(self) -> FloatArray:
        R = np.eye(7)
        R[:3, :3] = R[3:6, 3:6] = self.T_newest_own[:3, :3]
        return R @ self.covariance @ R.T

    def cylinder_newest(self) -> FloatArray:
        if self.cylinder is None:
            raise InputError("LocalMap: this keyframe has no cylinder")
        R, t = self.T_newest_own[:3, :3], self.T_newest_own[:3, 3]
        return np.concatenate(
            [R @ self.cylinder[:3] + t, R @ self.cylinder[3:6], self.cylinder[6:]]
        )


def first_per_voxel(points: FloatArray, voxel_m: float) -> NDArray[np.int64]:
    """Indices (M,) of the first point in each occupied voxel of edge ``voxel_m``, ascending."""
    if voxel_m <= 0 or len(points) == 0:
        return np.arange(len(points))
    keys = np.floor(points / voxel_m).astype(np.int64)
    keys -= keys.min(axis=0)
    extent = keys.max(axis=0) + 1
    linear = (keys[:, 0] * extent[1] + keys[:, 1]) * extent[2] + keys[:, 2]
    return np.sort(np.unique(linear, return_index=True)[1])
