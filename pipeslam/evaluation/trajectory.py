"""Trajectory errors against ground truth: APE (unaligned and SE(3)-aligned), RPE per metre.

All poses are ``T_map_base``.  The metrics are evo's
(:class:`evo.core.metrics.APE`, :class:`evo.core.metrics.RPE`); on top of
them the position error ``e_k = p_est,k − p_true,k`` of each associated pose
is split into an along-track part ``a_k = e_k · u_k`` and a cross-track part
``c_k = e_k − a_k u_k``, with ``u_k`` the unit tangent of the *true*
trajectory at that pose (central difference of the full-rate truth; the true
base x axis where the robot stands still).  ``a_k² + |c_k|² = |e_k|²``.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
from evo.core import filters, geometry, lie_algebra
from evo.core.metrics import APE, RPE, PoseRelation, StatisticsType, Unit
from evo.core.trajectory import PoseTrajectory3D
from numpy.typing import NDArray

from pipeslam.evaluation.association import Association, associate
from pipeslam.types import Trajectory

__all__ = ["align_se3", "trajectory_errors", "truth_tangents"]

FloatArray = NDArray[np.float64]
RPE_DELTA_M = 1.0
_STILL_M = 1e-6


def truth_tangents(truth: Trajectory) -> FloatArray:
    """Unit direction of travel (N, 3) in the map frame at every true pose.

    ``u_i ∝ p_{i+1} − p_{i−1}`` (one-sided at the ends); where the positions
    do not move (|Δp| < 1 µm) the true base x axis ``R_map_base[:, 0]`` is used.
    """
    p = truth.positions
    if len(truth) < 2:
        return truth.T_map_base[:, :3, 0].copy()
    d = np.gradient(p, axis=0)
    norm = np.linalg.norm(d, axis=1, keepdims=True)
    x_axis = truth.T_map_base[:, :3, 0]
    return np.where(norm > _STILL_M, d / np.maximum(norm, _STILL_M), x_axis)


def align_se3(est: PoseTrajectory3D, truth: PoseTrajectory3D) -> tuple[FloatArray, str]:
    """Rigid transform ``T_truthmap_estmap`` (4, 4) best aligning the estimate to the truth.

    Umeyama's least-squares fit of the positions without scale (evo's
    ``umeyama_alignment``).  A straight-line path leaves the roll about the
    line undetermined; then the rotation is the chordal mean of
    ``R_true,k · R_est,kᵀ`` (projected onto SO(3) by SVD) and
    ``t = p̄_true − R p̄_est``.  Returns the transform and the method used.
    """
    x, y = est.positions_xyz.T, truth.positions_xyz.T
    try:
        R, t, _ = geometry.umeyama_alignment(x, y, with_scale=False)
        return lie_algebra.se3(R, t), "umeyama"
    except geometry.GeometryException:
        R_true = np.asarray(truth.poses_se3)[:, :3, :3]
        R_est = np.asarray(est.poses_se3)[:, :3, :3]
        M = np.einsum("kij,klj->il", R_true, R_est)
        U, _, Vt = np.linalg.svd(M)
        S = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
        R = U @ S @ Vt
        t = y.mean(axis=1) - R @ x.mean(axis=1)
        return lie_algebra.se3(R, t), "orientations (positions on a line)"


def _ape(assoc: Association, evo_est: PoseTrajectory3D, tangents: FloatArray) -> dict[str, Any]:
    """APE statistics of ``evo_est`` against the associated truth, with the track split."""
    data = (assoc.evo_truth, evo_est)
    ape = APE(PoseRelation.translation_part)
    ape.process_data(data)
    rot = APE(PoseRelation.rotation_angle_deg)
    rot.process_data(data)
    e = evo_est.positions_xyz - assoc.evo_truth.positions_xyz
    u = tangents[assoc.idx_truth]
    along = np.einsum("ij,ij->i", e, u)
    cross = e - along[:, None] * u
    return {
        "rmse_m": ape.get_statistic(StatisticsType.rmse),
        "mean_m": ape.get_statistic(StatisticsType.mean),
        "max_m": ape.get_statistic(StatisticsType.max),
        "along_track_rmse_m": float(np.sqrt(np.mean(along**2))),
        "along_track_mean_m": float(np.mean(along)),
        "cross_track_rmse_m": float(np.sqrt(np.mean(np.sum(cross**2, axis=1)))),
        "rotation_rmse_deg": rot.get_statistic(StatisticsType.rmse),
    }


def _rpe(assoc: Association) -> dict[str, Any]:
    """Translational RPE over 1 m of true path; the whole path when it is shorter."""
    data = (assoc.evo_truth, assoc.evo_est)
    n = len(assoc)
    path_m = float(assoc.evo_truth.path_length) if n > 1 else 0.0
    if n < 2:
        return {
            "delta": None,
            "delta_unit": None,
            "delta_m": 0.0,
            "rmse_m": None,
            "mean_m": None,
            "pairs": 0,
            "note": "fewer than two associated poses: no relative error",
        }
    rpe = RPE(
        PoseRelation.translation_part,
        delta=RPE_DELTA_M,
        delta_unit=Unit.meters,
        all_pairs=False,
        pairs_from_reference=True,
    )
    result: dict[str, Any] = {"delta": RPE_DELTA_M, "delta_unit": "m", "delta_m": RPE_DELTA_M}
    try:
        rpe.process_data(data)
    except filters.FilterException:
        rpe = RPE(PoseRelation.translation_part, delta=n - 1, delta_unit=Unit.frames)
        rpe.process_data(data)
        result = {
            "delta": n - 1,
            "delta_unit": "frames",
            "delta_m": path_m,
            "note": f"true path {path_m:.3f} m is shorter than {RPE_DELTA_M:g} m: "
            f"RPE over the whole path (first to last pose)",
        }
    result.update(
        rmse_m=rpe.get_statistic(StatisticsType.rmse),
        mean_m=rpe.get_statistic(StatisticsType.mean),
        pairs=int(rpe.error.shape[0]),
    )
    return result


def trajectory_errors(
    est: Trajectory, truth: Trajectory, *, max_dt_s: float = 0.01
) -> dict[str, Any]:
    """APE (unaligned and SE(3)-aligned) and RPE per metre of ``est`` against ``truth``.

    Parameters
    ----------
    est, truth
        Base poses in the map frame (``T_map_base``); the truth at the run's
        rate or faster.
    max_dt_s
        Stamp tolerance of the nearest-time association, seconds.

    Returns
    -------
    dict
        ``matched_poses``, ``ape_unaligned`` and ``ape_aligned`` (``rmse_m``,
        ``mean_m``, ``max_m``, ``along_track_rmse_m``, ``along_track_mean_m``,
        ``cross_track_rmse_m``, ``rotation_rmse_deg``; the aligned one also
        ``alignment`` and ``T_align`` (4×4, truth map ← estimated map)),
        and ``rpe`` (``delta``, ``delta_unit``, ``delta_m``, ``rmse_m``,
        ``mean_m``, ``pairs``, and a ``note`` when the 1 m delta did not fit).

    Raises
    ------
    InputError
        When no poses associate within ``max_dt_s``.
    """
    assoc = associate(est, truth, max_dt_s=max_dt_s)
    tangents = truth_tangents(truth)
    aligned = copy.deepcopy(assoc.evo_est)
    T_align, method = align_se3(aligned, assoc.evo_truth)
    aligned.transform(T_align)
    ape_aligned = _ape(assoc, aligned, tangents)
    ape_aligned.update(alignment=method, T_align=T_align.tolist())
    return {
        "matched_poses": len(assoc),
        "estimated_poses": len(est),
        "true_poses": len(truth),
        "max_dt_s": max_dt_s,
        "ape_unaligned": _ape(assoc, assoc.evo_est, tangents),
        "ape_aligned": ape_aligned,
        "rpe": _rpe(assoc),
    }
