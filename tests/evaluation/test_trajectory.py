"""APE (unaligned, aligned, along/cross-track split) and RPE against closed-form answers."""

from __future__ import annotations

import numpy as np
import pytest
from eval_fixtures import make_truth, path_and_tangent, subsample

from pipeslam.errors import InputError
from pipeslam.evaluation import associate, trajectory_errors, truth_tangents
from pipeslam.geometry import make_transform, matrix_from_rpy
from pipeslam.types import Trajectory


def shifted(traj: Trajectory, offsets: np.ndarray) -> Trajectory:
    """``traj`` with each position moved by ``offsets`` (N, 3) in the map frame."""
    T = traj.T_map_base.copy()
    T[:, :3, 3] += offsets
    return Trajectory(t_ns=traj.t_ns.copy(), T_map_base=T)


def test_truth_against_itself_has_zero_errors() -> None:
    truth = make_truth()
    res = trajectory_errors(subsample(truth, 10), truth)
    assert res["matched_poses"] == len(subsample(truth, 10))
    for variant in ("ape_unaligned", "ape_aligned"):
        ape = res[variant]
        for key in ("rmse_m", "mean_m", "max_m", "along_track_rmse_m", "cross_track_rmse_m"):
            assert ape[key] == pytest.approx(0.0, abs=1e-9), (variant, key)
        assert ape["rotation_rmse_deg"] == pytest.approx(0.0, abs=1e-5)
    assert res["rpe"]["delta_unit"] == "m"
    assert res["rpe"]["rmse_m"] == pytest.approx(0.0, abs=1e-9)
    assert res["rpe"]["pairs"] >= 1


def test_constant_10cm_shift_is_10cm_unaligned_and_zero_aligned() -> None:
    truth = make_truth()
    est = shifted(subsample(truth, 10), np.tile([0.0, 0.06, 0.08], (len(subsample(truth, 10)), 1)))
    res = trajectory_errors(est, truth)
    ape = res["ape_unaligned"]
    assert ape["rmse_m"] == pytest.approx(0.10, abs=1e-9)
    assert ape["mean_m"] == pytest.approx(0.10, abs=1e-9)
    assert ape["max_m"] == pytest.approx(0.10, abs=1e-9)
    assert np.hypot(ape["along_track_rmse_m"], ape["cross_track_rmse_m"]) == pytest.approx(0.10, abs=1e-9)
    assert res["ape_aligned"]["rmse_m"] == pytest.approx(0.0, abs=1e-9)
    assert res["ape_aligned"]["alignment"] == "umeyama"


def test_shift_along_travel_is_all_along_track() -> None:
    truth = make_truth()
    est = subsample(truth, 10)
    _, u = path_and_tangent(est.positions[:, 0])
    res = trajectory_errors(shifted(est, 0.10 * u), truth)["ape_unaligned"]
    assert res["rmse_m"] == pytest.approx(0.10, abs=1e-9)
    assert res["along_track_rmse_m"] == pytest.approx(0.10, abs=1e-5)
    assert res["along_track_mean_m"] == pytest.approx(0.10, abs=1e-5)
    assert res["cross_track_rmse_m"] == pytest.approx(0.0, abs=1e-4)


def test_shift_across_travel_is_all_cross_track() -> None:
    truth = make_truth()
    est = subsample(truth, 10)
    left = est.T_map_base[:, :3, 1]  # base y, perpendicular to the direction of travel
    res = trajectory_errors(shifted(est, 0.10 * left), truth)["ape_unaligned"]
    assert res["rmse_m"] == pytest.approx(0.10, abs=1e-9)
    assert res["cross_track_rmse_m"] == pytest.approx(0.10, abs=1e-5)
    assert res["along_track_rmse_m"] == pytest.approx(0.0, abs=1e-4)


def test_tangents_follow_the_curve_and_fall_back_to_x_axis_when_still() -> None:
    truth = make_truth()
    _, u = path_and_tangent(truth.positions[:, 0])
    tangents = truth_tangents(truth)
    assert np.max(np.linalg.norm(tangents - u, axis=1)) < 1e-3
    still = Trajectory(t_ns=np.arange(5, dtype=np.int64), T_map_base=np.repeat(truth.T_map_base[-1:], 5, axis=0))
    np.testing.assert_allclose(truth_tangents(still), still.T_map_base[:, :3, 0])


def test_straight_path_alignment_uses_orientations() -> None:
    truth = make_truth(duration_s=5.0, straight_m=10.0)  # 1 m, on a line
    est_T = make_transform(matrix_from_rpy([0.02, -0.01, 0.03]), [0.05, -0.02, 0.01]) @ truth.T_map_base
    est = Trajectory(t_ns=truth.t_ns.copy(), T_map_base=est_T)
    res = trajectory_errors(est, truth)
    assert res["ape_unaligned"]["rmse_m"] > 0.05
    assert res["ape_aligned"]["alignment"].startswith("orientations")
    assert res["ape_aligned"]["rmse_m"] == pytest.approx(0.0, abs=1e-9)


def test_rpe_of_one_percent_scale_error_is_one_cm_per_metre() -> None:
    truth = make_truth(duration_s=20.0, straight_m=10.0)  # 4 m straight
    est = subsample(truth, 10)
    T = est.T_map_base.copy()
    T[:, 0, 3] *= 1.01
    res = trajectory_errors(Trajectory(t_ns=est.t_ns, T_map_base=T), truth)["rpe"]
    assert res["delta_unit"] == "m"
    assert res["pairs"] >= 3
    assert res["mean_m"] == pytest.approx(0.01, abs=3e-4)


def test_rpe_on_a_path_shorter_than_a_metre_uses_the_whole_path() -> None:
    truth = make_truth(duration_s=2.0)  # 0.4 m
    est = shifted(subsample(truth, 10), np.zeros((len(subsample(truth, 10)), 3)))
    T = est.T_map_base.copy()
    T[-1, 0, 3] += 0.02
    res = trajectory_errors(Trajectory(t_ns=est.t_ns, T_map_base=T), truth)["rpe"]
    assert res["delta_unit"] == "frames"
    assert res["delta"] == len(est) - 1
    assert res["delta_m"] == pytest.approx(0.4, abs=1e-6)
    assert "shorter than 1 m" in res["note"]
    assert res["rmse_m"] == pytest.approx(0.02, abs=1e-9)


def test_association_takes_the_nearest_stamp_within_tolerance() -> None:
    truth = make_truth()
    est = subsample(truth, 10)
    rng = np.random.default_rng(3)
    jitter = rng.integers(-3_000_000, 3_000_000, size=len(est))  # ±3 ms against 10 ms truth steps
    est_j = Trajectory(t_ns=est.t_ns + jitter, T_map_base=est.T_map_base)
    assoc = associate(est_j, truth, max_dt_s=0.01)
    np.testing.assert_array_equal(assoc.idx_truth, np.arange(0, len(truth), 10))
    np.testing.assert_array_equal(assoc.idx_est, np.arange(len(est)))


def test_no_time_overlap_raises() -> None:
    truth = make_truth()
    est = Trajectory(t_ns=truth.t_ns + 10**12, T_map_base=truth.T_map_base)
    with pytest.raises(InputError, match=r"no estimated pose is within 10 ms of a true pose"):
        trajectory_errors(est, truth)
