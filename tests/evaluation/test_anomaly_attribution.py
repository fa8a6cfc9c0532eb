"""How much of an anomaly's chainage error the trajectory explains: a stretched estimate."""

from __future__ import annotations

import numpy as np
import pytest

from pipeslam.errors import InputError
from pipeslam.evaluation.anomalies import (
    attribute_to_trajectory,
    match_anomalies,
    trajectory_chainage_shift,
)
from pipeslam.types import Trajectory


def _straight(x: np.ndarray, t_ns: np.ndarray) -> Trajectory:
    T = np.tile(np.eye(4), (len(x), 1, 1))
    T[:, 0, 3] = x
    T[:, 2, 3] = -0.05  # the base rides below the axis
    return Trajectory(t_ns=t_ns, T_map_base=T)


def test_a_two_percent_stretch_is_taken_off_and_the_analysis_error_remains():
    t_ns = np.arange(200, dtype=np.int64) * 50_000_000
    x_true = np.linspace(0.0, 10.0, 200)
    truth, est = _straight(x_true, t_ns), _straight(1.02 * x_true, t_ns)
    axis = np.stack([np.arange(-1.0, 12.0, 0.05), np.zeros(260), np.zeros(260)], axis=1)
    s_true, shift = trajectory_chainage_shift(est, truth, axis, axis[:, 0])
    np.testing.assert_allclose(shift, 0.02 * s_true, atol=1e-9)
    true = [{"kind": "dent", "chainage_m": 2.0}, {"kind": "dent", "chainage_m": 8.0}]
    # the map is stretched with the trajectory, and the analysis adds +1 cm and -2 cm of its own
    reported = [
        {"kind": "dent", "chainage_m": 2.04 + 0.01},
        {"kind": "dent", "chainage_m": 8.16 - 0.02},
    ]
    matches = match_anomalies(reported, true, tol=0.2)["matches"]
    out = {m["true_chainage_m"]: m for m in attribute_to_trajectory(matches, s_true, shift)}
    assert out[2.0]["trajectory_shift_m"] == pytest.approx(0.04, abs=1e-9)
    assert out[2.0]["residual_chainage_error_m"] == pytest.approx(0.01, abs=1e-9)
    assert out[8.0]["trajectory_shift_m"] == pytest.approx(0.16, abs=1e-9)
    assert out[8.0]["residual_chainage_error_m"] == pytest.approx(-0.02, abs=1e-9)


def test_a_malformed_centerline_is_named():
    t_ns = np.arange(3, dtype=np.int64)
    traj = _straight(np.arange(3.0), t_ns)
    with pytest.raises(InputError, match=r"centerline: expected xyz \(M>=2, 3\)"):
        trajectory_chainage_shift(traj, traj, np.zeros((5, 2)), np.zeros(5))
