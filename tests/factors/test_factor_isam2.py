"""The factors inside iSAM2, one keyframe at a time, reproduce the batch solution."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest
from pipe_problem import make_problem, solve_custom
from pipeslam.factors import A, R, X, make_cylinder_factor


def test_isam2_matches_batch_with_a_fine_relinearization_threshold() -> None:
    p = make_problem(1, initial_radius=0.31)
    batch, marginals = solve_custom(p)
    params = gtsam.ISAM2Params()
    params.relinearizeSkip = 1
    # The default threshold 0.1 (rad, m) leaves cm-off poses at their first linearization
    # and biases the radius by ~30σ; mm-level geometry needs ≤ 1e-3.
    params.setRelinearizeThreshold(1e-3)
    isam = gtsam.ISAM2(params)
    added: set[int] = set()
    for k in range(len(p.poses)):
        known = {X(j) for j in range(k + 1)} | {A(0), R(0)}
        factors = gtsam.NonlinearFactorGraph()
        values = gtsam.Values()
        values.insert(X(k), p.initial.atPose3(X(k)))
        if k == 0:
            values.insert(A(0), p.initial.atPose3(A(0)))
            values.insert(R(0), p.initial.atVector(R(0)))
        for i in range(p.base.size()):
            if i not in added and set(p.base.at(i).keys()) <= known:
                factors.add(p.base.at(i))
                added.add(i)
        factors.add(make_cylinder_factor(X(k), A(0), R(0), p.points_base[k], p.sigma_m))
        isam.update(factors, values)
    for _ in range(3):
        isam.update()
    est = isam.calculateEstimate()
    sigma_r = np.sqrt(marginals.marginalCovariance(R(0))[0, 0])
    assert abs(float(est.atVector(R(0))[0] - batch.atVector(R(0))[0])) < 0.01 * sigma_r
    assert np.sqrt(isam.marginalCovariance(R(0))[0, 0]) == pytest.approx(sigma_r, rel=1e-3)
    for k in range(len(p.poses)):
        d = est.atPose3(X(k)).translation() - batch.atPose3(X(k)).translation()
        sig = np.sqrt(np.diag(marginals.marginalCovariance(X(k)))[3:])
        assert np.linalg.norm(d) < 0.05 * sig.min()
