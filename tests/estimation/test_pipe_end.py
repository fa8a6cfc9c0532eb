"""The rim of an open end, measured from a keyframe's wall points."""

from __future__ import annotations

import numpy as np
import pytest

from pipeslam.errors import InputError
from pipeslam.estimation.pipe_end import rim_measurement

_KW = dict(tail_points=8, n_sectors=12, min_sectors=8, min_points=20, sigma_floor_m=1e-4)


def _wall(
    rng: np.random.Generator, rim_s: float, n: int, radius: float = 0.2
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(n, 3) wall points of a tilted pipe, uniform along the axis up to ``rim_s``; axis point and direction."""
    d = np.array([1.0, 0.05, -0.02])
    d /= np.linalg.norm(d)
    p0 = np.array([0.0, 0.01, 0.08])
    e1 = np.cross(d, [0.0, 0.0, 1.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(d, e1)
    s = rng.uniform(rim_s - 0.8, rim_s, n)
    phi = rng.uniform(-np.pi, np.pi, n)
    pts = p0 + s[:, None] * d + radius * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2)
    return pts, p0, d


@pytest.mark.parametrize("n", [600, 6000])
def test_rim_bias_is_a_small_part_of_the_point_spacing(n: int) -> None:
    """200 seeded draws: the rim's mean error is below 0.15 of the spacing of a sector's points
    (a sector's last point alone lies one spacing short on average), and its σ is honest."""
    rng = np.random.default_rng(7)
    errors, sigmas = [], []
    for _ in range(200):
        pts, p0, d = _wall(rng, 1.5, n)
        rim = rim_measurement(pts, p0, d, **_KW)
        assert rim is not None
        errors.append(float((rim.q_base - p0) @ d) - 1.5)
        sigmas.append(rim.sigma_axial_m)
    errors_a = np.asarray(errors)
    spacing = 0.8 / (n / 12)  # mean spacing of a sector's points along the axis
    standard_error = errors_a.std() / np.sqrt(len(errors_a))
    assert abs(errors_a.mean()) < 0.15 * spacing + 3.0 * standard_error
    assert 0.5 < errors_a.std() / np.sqrt(np.mean(np.square(sigmas))) < 2.0


def test_too_few_sectors_give_no_rim() -> None:
    rng = np.random.default_rng(8)
    pts, p0, d = _wall(rng, 1.0, 3000)
    rel = pts - p0
    upper = rel @ np.array([0.0, 0.0, 1.0]) > 0.0  # only the upper half of the wall seen
    assert rim_measurement(pts[upper], p0, d, **_KW) is None
    assert rim_measurement(pts, p0, -d, **_KW) is not None  # either sign of the axis


def test_rejects_wrong_shapes() -> None:
    with pytest.raises(InputError, match=r"rim_measurement needs \(N, 3\), \(3,\), \(3,\)"):
        rim_measurement(np.zeros((5, 2)), np.zeros(3), np.array([1.0, 0, 0]), **_KW)
