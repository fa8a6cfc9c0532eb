"""The estimator's compact keyframe map store, placed in the map frame once the poses are solved.

Each keyframe keeps its map points in its own base frame as float32 until
:meth:`pipeslam.estimation.slam.PipeSlam.finish` has the solved poses
``T_map_base``; :func:`place_map` then writes them into one map-frame array
(``p_map = R_map_base · p_base + t_map_base``), releasing each keyframe's copy
as it goes, so the map is never held twice.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pipeslam.memory import release_free_memory

__all__ = ["Keyframe", "place_map", "weak_information"]


@dataclass(slots=True)
class Keyframe:
    """A keyframe's map points, kept compact until :func:`place_map` places them.

    ``points_base`` (n, 3) is stored as float32 in the keyframe's own base
    frame, where every point lies within the sensor's range of the origin
    (a few metres at most), so rounding stays below ~1e-7 m per metre of
    range (float32's 2⁻²⁴ relative precision); ``sigma_m`` (n,) float32.
    A 1 km ring mission holds ~2·10⁷ map points: 16 instead of 32 bytes each.
    """

    index: int
    t_ns: int
    distance_m: float
    points_base: NDArray[np.float32] | NDArray[np.float64]  # float32 once stored
    sigma_m: NDArray[np.float32] | NDArray[np.float64] | None
    info_eigenvalues: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        self.points_base = np.asarray(self.points_base, dtype=np.float32)
        if self.sigma_m is not None:
            self.sigma_m = np.asarray(self.sigma_m, dtype=np.float32)


def place_map(
    keyframes: list[Keyframe], T_map_base: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float32] | None, NDArray[np.int64]]:
    """Every keyframe's points in the map frame, ``p_map = T_map_base[k] · p_base``.

    Returns ``points_map`` (N, 3) float64, ``point_sigma_m`` (N,) float32
    (None unless every keyframe has σ) and ``point_pose_index`` (N,), in
    keyframe order.  Each keyframe's compact copy is released once placed,
    so the map is never held twice.
    """
    counts = np.array([len(kf.points_base) for kf in keyframes], dtype=np.int64)
    ends = np.cumsum(counts)
    points_map = np.empty((int(ends[-1]), 3))
    with_sigma = all(kf.sigma_m is not None for kf in keyframes)
    sigma = np.empty(len(points_map), dtype=np.float32) if with_sigma else None
    for i, kf in enumerate(keyframes):
        lo, hi = ends[i] - counts[i], ends[i]
        points_map[lo:hi] = kf.points_base @ T_map_base[i, :3, :3].T + T_map_base[i, :3, 3]
        if sigma is not None:
            sigma[lo:hi] = kf.sigma_m
        kf.points_base, kf.sigma_m = np.zeros((0, 3), np.float32), None
        if i % 1024 == 1023:  # hand the freed copies back as we go: the peak is one map, not two
            release_free_memory()
    return points_map, sigma, np.repeat(np.arange(len(counts), dtype=np.int64), counts)


def weak_information(keyframes: list[Keyframe]) -> NDArray[np.float64] | None:
    """The keyframes' registration information eigenvalues, (K, 6) in keyframe order.

    A keyframe without a registration (the first, or any ring keyframe) has a
    NaN row; None when no keyframe has one.
    """
    rows = [kf.info_eigenvalues for kf in keyframes]
    if not any(r is not None for r in rows):
        return None
    return np.stack([r if r is not None else np.full(6, np.nan) for r in rows])
