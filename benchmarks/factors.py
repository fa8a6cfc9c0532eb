"""Microseconds per linearization of each pipeslam factor, custom and built-in.

Run: ``.venv/bin/python benchmarks/factors.py [--repeat N]``.  Fixed seed; each
factor is linearized ``repeat`` times at one random non-trivial point and the
best of 20 rounds is reported (µs per ``factor.linearize(values)`` call).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from functools import partial

import gtsam
import numpy as np
from pipeslam.factors import (
    A,
    AxisFit,
    G,
    R,
    X,
    make_accel_gravity_factor,
    make_attitude_factor,
    make_axis_fit_factors,
    make_bend_factor,
    make_cylinder_factor,
    make_encoder_between_factor,
    make_encoder_factor,
    make_gyro_factor,
    make_icp_factor,
    make_joint_between_factor,
    make_joint_factor,
    make_ring_factor,
)


def _pose(rng: np.random.Generator) -> gtsam.Pose3:
    return gtsam.Pose3.Expmap(np.concatenate([rng.normal(0, 0.3, 3), rng.normal(0, 1.0, 3)]))


def _wall(rng: np.random.Generator, n: int) -> np.ndarray:
    th = rng.uniform(-np.pi, np.pi, n)
    return np.column_stack([rng.uniform(0.5, 3.0, n), 0.3 * np.cos(th), 0.3 * np.sin(th)])


def _cases(
    rng: np.random.Generator, v: gtsam.Values
) -> list[tuple[str, str, gtsam.NonlinearFactor]]:
    sig3 = [0.005, 0.002, 0.002]
    dR = _pose(rng).rotation().matrix()
    fit = AxisFit(np.array([1.0, 0.05, 0.0]), np.array([1.0, 0.0, 0.0]), 0.3, 1e-3, 1e-3, 1e-4)
    axis_between, radius_prior = make_axis_fit_factors(X(0), A(0), R(0), fit, v)
    cov = np.tile(np.diag([1e-6, 4e-6, 4e-6]), (200, 1, 1))
    return [
        ("encoder", "custom", make_encoder_factor(X(0), X(1), 0.5, sig3)),
        ("encoder+gyro", "built-in", make_encoder_between_factor(X(0), X(1), 0.5, sig3, dR, 0.01)),
        ("attitude", "built-in", make_attitude_factor(X(0), [0.0, 0.1, 1.0], 0.01)),
        ("accel gravity", "custom", make_accel_gravity_factor(X(0), G(0), [0.0, 0.1, 1.0], 0.01)),
        ("gyro", "built-in", make_gyro_factor(X(0), X(1), dR, 0.01, v)),
        ("icp", "built-in", make_icp_factor(X(0), X(1), _pose(rng), np.eye(6) * 1e4)),
        *[
            (
                f"cylinder N={n}",
                "custom",
                make_cylinder_factor(X(0), A(0), R(0), _wall(rng, n), 0.005),
            )
            for n in (50, 200, 1000)
        ],
        (
            "cylinder N=200 huber",
            "custom",
            make_cylinder_factor(X(0), A(0), R(0), _wall(rng, 200), 0.005, kernel="huber"),
        ),
        ("ring N=200", "custom", make_ring_factor(X(0), A(0), R(0), _wall(rng, 200), cov)),
        ("axis fit (between)", "built-in", axis_between),
        ("axis fit (radius prior)", "built-in", radius_prior),
        ("joint", "custom", make_joint_factor(A(0), A(1), 0.02, 0.005)),
        ("joint", "built-in", make_joint_between_factor(A(0), A(1), 0.02, 0.005, v)),
        ("bend", "custom", make_bend_factor(A(0), A(1), 0.01)),
    ]


def _time_us(fn: Callable[[], object], repeat: int, rounds: int = 20) -> float:
    """Best over ``rounds`` of the mean time of ``repeat`` calls (robust to a busy machine)."""
    best = np.inf
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(repeat):
            fn()
        best = min(best, (time.perf_counter() - t0) / repeat)
    return best * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=200)
    args = parser.parse_args()
    rng = np.random.default_rng(2024)
    v = gtsam.Values()
    for k in range(2):
        v.insert(X(k), _pose(rng))
        v.insert(A(k), _pose(rng))
        v.insert(R(k), np.array([0.3]))
    v.insert(G(0), np.array([0.001, -0.002, 0.0]))
    print(f"{'factor':<26}{'kind':<10}{'µs/linearize':>14}")
    for name, kind, factor in _cases(rng, v):
        us = _time_us(partial(factor.linearize, v), args.repeat)
        print(f"{name:<26}{kind:<10}{us:>14.1f}")


if __name__ == "__main__":
    main()
