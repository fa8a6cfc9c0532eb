"""A 15 cm wheel slip in a jointed pipe: the axial links hold the trajectory, the encoder's kernel gives way."""

from __future__ import annotations

import sys
from pathlib import Path

import gtsam
import numpy as np
from pipeslam.factors.keys import C, X
from pipeslam.factors.wheel_calibration import (
    make_calibrated_encoder_factor,
    make_calibration_prior,
)

from pipeslam.estimation.axial_links import AxialLinker
from pipeslam.estimation.smoother import gauss_newton
from pipeslam.frontend.axial_profile import axial_profile

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "frontend"))
from test_axial_profile import RADIUS, wall_points

STEP = 0.1
N = 31  # keyframes every 10 cm over 3 m
SLIP = {10: 0.05, 11: 0.05, 12: 0.05}  # extra wheel travel of steps 10-12: 15 cm
JOINTS = (0.85, 1.6, 2.45, 3.3, 4.1, 4.9)  # pipe stations of the joint gaps, 0.75-0.85 m apart
MATCH = {"search_m": 0.25, "min_score": 10.0, "max_ratio": 0.45, "exclusion_m": 0.01, "sigma_scale": 4.0,
         "sigma_floor_m": 3e-4}


def _solve(with_links: bool) -> tuple[np.ndarray, np.ndarray, int]:
    """Final x of every pose, the encoder steps' whitened along-track errors, and the links made."""
    rng = np.random.default_rng(7)
    truth = STEP * np.arange(N)
    wheel = np.array([STEP + SLIP.get(k, 0.0) for k in range(N - 1)])
    dead = np.r_[0.0, np.cumsum(wheel)]
    graph = gtsam.NonlinearFactorGraph()
    values = gtsam.Values()
    loose = gtsam.noiseModel.Diagonal.Sigmas(np.r_[np.full(3, 1e-4), np.full(3, 10.0)])  # attitude known
    graph.add(gtsam.PriorFactorPose3(X(0), gtsam.Pose3(), gtsam.noiseModel.Isotropic.Sigma(6, 1e-4)))
    graph.add(make_calibration_prior(C(0), 0.01, np.radians(1.0)))
    values.insert(C(0), np.array([1.0, 0.0, 0.0]))
    linker = AxialLinker(min_baseline_m=0.5, max_baseline_m=1.35, max_links=3, min_overlap_m=0.3, match=MATCH,
                         kernel_width=3.0)
    encoder = []
    for k in range(N):
        T = np.eye(4)
        T[0, 3] = dead[k]
        values.insert(X(k), gtsam.Pose3(T))
        graph.add(gtsam.PriorFactorPose3(X(k), gtsam.Pose3(T), loose))
        if k:
            f = make_calibrated_encoder_factor(X(k - 1), X(k), C(0), [wheel[k - 1], 0, 0], [6e-4, 2.3e-3, 2.3e-3])
            graph.add(f)
            encoder.append(f)
        if with_links:  # the keyframe sees the wall 0.3-3 m ahead of where it truly is
            points = wall_points(rng, 40_000, (0.3, 3.0), gaps_m=tuple(j - truth[k] for j in JOINTS))
            profile = axial_profile(points, np.zeros(3), np.array([1.0, 0.0, 0.0]), RADIUS)
            for link in linker.links(k, profile, dead[k], T, values):
                graph.add(link)
    result = gauss_newton(graph, values)
    x = np.array([result.atPose3(X(k)).translation()[0] for k in range(N)])
    along = np.array([f.unwhitenedError(result)[0] / 6e-4 for f in encoder])
    return x - truth, along, len(linker.matched)


def test_links_reject_the_slip_that_dead_reckoning_keeps() -> None:
    err_links, along, n_links = _solve(with_links=True)
    err_plain, _, _ = _solve(with_links=False)
    assert n_links >= 20
    # without links nothing contradicts the wheels: every pose after the slip is 15 cm ahead
    assert np.all(np.abs(err_plain[14:] - 0.15) < 0.01)
    # with them the trajectory after the slip stays within 3 mm of the truth ...
    assert np.max(np.abs(err_links)) < 3e-3
    # ... and the slipping steps are the encoder's outliers (about 50 mm / 0.6 mm each), the rest fit
    assert np.all(np.abs(along[[10, 11, 12]]) > 50.0)
    assert np.max(np.abs(np.delete(along, [10, 11, 12]))) < 3.0
