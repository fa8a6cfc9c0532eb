"""Pairing estimated poses with true poses by time stamp, through evo.

Both trajectories are handed to :func:`evo.core.sync.associate_trajectories`
(nearest stamp within a tolerance); the indices of the paired poses in the
original trajectories are recovered from the stamps evo kept, so that the
metrics can also use what evo does not carry (covariances, the truth's
full-rate tangent).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from evo.core.sync import SyncException, associate_trajectories
from evo.core.trajectory import PoseTrajectory3D
from numpy.typing import NDArray

from pipeslam.errors import InputError
from pipeslam.types import Trajectory

__all__ = ["Association", "associate", "to_evo"]


@dataclass(frozen=True, slots=True)
class Association:
    """Poses paired by time: ``est.T_map_base[idx_est[k]]`` ↔ ``truth.T_map_base[idx_truth[k]]``.

    ``evo_est`` and ``evo_truth`` are evo's synchronised copies (same length,
    time in seconds relative to ``t0_ns``); ``max_dt_s`` the tolerance used.
    """

    idx_est: NDArray[np.int64]
    idx_truth: NDArray[np.int64]
    evo_est: PoseTrajectory3D
    evo_truth: PoseTrajectory3D
    t0_ns: int
    max_dt_s: float

    def __len__(self) -> int:
        return int(self.idx_est.shape[0])


def to_evo(trajectory: Trajectory, t0_ns: int, name: str) -> PoseTrajectory3D:
    """evo trajectory of ``trajectory.T_map_base`` with stamps ``(t_ns - t0_ns)·1e-9`` s.

    Stamps are taken relative to ``t0_ns`` so that float seconds keep
    nanosecond-level resolution even for epoch time stamps.
    """
    stamps = (trajectory.t_ns - np.int64(t0_ns)).astype(float) * 1e-9
    return PoseTrajectory3D(poses_se3=list(trajectory.T_map_base), timestamps=stamps, name=name)


def associate(est: Trajectory, truth: Trajectory, *, max_dt_s: float = 0.01) -> Association:
    """Pair each pose of the sparser trajectory with the nearest-in-time pose of the other.

    Parameters
    ----------
    est, truth
        Base poses in the map frame (``T_map_base``), stamps in ns.
    max_dt_s
        Largest accepted stamp difference in seconds.

    Raises
    ------
    InputError
        When either trajectory is empty or no stamps pair within ``max_dt_s``.
    """
    if len(est) == 0 or len(truth) == 0:
        which = "estimated" if len(est) == 0 else "true"
        raise InputError(f"the {which} trajectory has no poses")
    t0_ns = int(min(est.t_ns[0], truth.t_ns[0]))
    evo_est_full = to_evo(est, t0_ns, "estimate")
    evo_truth_full = to_evo(truth, t0_ns, "truth")
    try:
        evo_est, evo_truth = associate_trajectories(evo_est_full, evo_truth_full, max_diff=max_dt_s)
    except SyncException as err:
        raise InputError(
            f"no estimated pose is within {max_dt_s * 1e3:g} ms of a true pose "
            f"(estimate {_span(est)}, truth {_span(truth)})"
        ) from err
    idx_est = _indices_of(evo_est_full.timestamps, evo_est.timestamps)
    idx_truth = _indices_of(evo_truth_full.timestamps, evo_truth.timestamps)
    return Association(idx_est, idx_truth, evo_est, evo_truth, t0_ns, max_dt_s)


def _indices_of(
    full_stamps: NDArray[np.float64], kept_stamps: NDArray[np.float64]
) -> NDArray[np.int64]:
    """Indices in the sorted ``full_stamps`` of the (copied, hence equal) ``kept_stamps``."""
    idx = np.searchsorted(full_stamps, kept_stamps)
    return np.clip(idx, 0, full_stamps.shape[0] - 1).astype(np.int64)


def _span(trajectory: Trajectory) -> str:
    return f"{trajectory.t_ns[0] * 1e-9:.3f}..{trajectory.t_ns[-1] * 1e-9:.3f} s"
