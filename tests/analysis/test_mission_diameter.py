"""The mission diameter's σ: independent parts average down, a mission-wide part does not."""

from __future__ import annotations

import numpy as np
import pytest

from pipeslam.analysis.segments import Segment, mission_diameter


def _segments(n: int, sigma_m: float) -> list[Segment]:
    return [Segment(float(i), float(i + 1), "straight", 0.3 + 1e-5 * i, sigma_m, 0.0, "piece") for i in range(n)]


def test_independent_sigmas_average_down_by_root_n() -> None:
    d, s = mission_diameter(_segments(4, 2e-5))
    assert d == pytest.approx(0.3 + 1.5e-5)
    assert s == pytest.approx(1e-5)  # 2e-5 / sqrt(4)


def test_a_shared_sigma_is_not_averaged_away() -> None:
    shared = 1e-5
    total = float(np.hypot(2e-5, shared))  # each segment: independent 2e-5 plus the shared 1e-5
    _, s = mission_diameter(_segments(4, total), shared)
    assert s == pytest.approx(np.hypot(1e-5, shared))
    _, s_many = mission_diameter(_segments(400, total), shared)
    assert s_many == pytest.approx(np.hypot(1e-6, shared))
    assert s_many > shared  # never below the shared part, however many segments
