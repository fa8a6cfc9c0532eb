"""The rim of an open end, measured from a keyframe's wall points."""

from __future__ import annotations

import numpy as np
import pytest

from pipeslam.errors import InputError
from pipeslam.estimation.pipe_end import rim_measurement, rim_wall_points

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
@pytest.mark.parametrize("noise_m", [0.0, 0.002])
def test_rim_bias_is_a_small_part_of_the_point_spacing(n: int, noise_m: float) -> None:
    """200 seeded draws: the rim's mean error is below 0.15 of the spacing of a sector's points
    (a sector's last point alone lies one spacing short on average), exact points or points
    moved along the axis by a range noise of 2 mm (a ray near the rim runs along the wall); its
    σ is honest with the noise and, with exact points, at most 3× too wide (never too narrow)."""
    rng = np.random.default_rng(7)
    errors, sigmas = [], []
    for _ in range(200):
        pts, p0, d = _wall(rng, 1.5, n)
        pts = pts + noise_m * rng.standard_normal(len(pts))[:, None] * d
        rim = rim_measurement(pts, p0, d, **_KW)
        assert rim is not None
        errors.append(float((rim.q_base - p0) @ d) - 1.5)
        sigmas.append(rim.sigma_axial_m)
    errors_a = np.asarray(errors)
    spacing = 0.8 / (n / 12)  # mean spacing of a sector's points along the axis
    standard_error = errors_a.std() / np.sqrt(len(errors_a))
    assert abs(errors_a.mean()) < 0.15 * spacing + 3.0 * standard_error
    ratio = errors_a.std() / np.sqrt(np.mean(np.square(sigmas)))
    assert (0.5 if noise_m else 0.33) < ratio < 2.0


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


def _centroids(pts: np.ndarray, voxel: float) -> np.ndarray:
    """Voxel centroids of ``pts`` (as the front end keeps a keyframe)."""
    _, inverse = np.unique(np.floor(pts / voxel).astype(np.int64), axis=0, return_inverse=True)
    inverse = inverse.ravel()
    sums = np.zeros((inverse.max() + 1, 3))
    np.add.at(sums, inverse, pts)
    return sums / np.bincount(inverse)[:, None]


def test_raw_wall_points_leave_out_an_end_wall_and_debris() -> None:
    """A wall up to the rim at s = 1.5 m, a plane 0.3 m behind it (an end wall) and points off the wall,
    the wall labelled by its 1 cm centroids: exactly the wall's raw points are picked, and they give
    the rim to 0.15 of a sector's point spacing over 50 seeded draws."""
    rng = np.random.default_rng(11)
    raw_err = []
    for _ in range(50):
        pts, p0, d = _wall(rng, 1.5, 6000)
        e1 = np.cross(d, [0.0, 0.0, 1.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(d, e1)
        r = 0.2 * np.sqrt(rng.uniform(0.0, 1.0, 2000))
        phi = rng.uniform(-np.pi, np.pi, 2000)
        behind = p0 + 1.8 * d + r[:, None] * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2)
        inside = p0 + rng.uniform(0.2, 1.4, 500)[:, None] * d + 0.05 * e1  # debris well off the wall
        raw = np.vstack([pts, behind, inside])
        wall = _centroids(pts, 0.01)
        picked = rim_wall_points(raw, wall, p0, d, 0.2, band_m=0.04, reach_m=0.01)
        assert len(picked) == len(pts)  # the wall's points all in, the end wall's and the debris out
        raw_err.append(float((rim_measurement(picked, p0, d, **_KW).q_base - p0) @ d) - 1.5)
    spacing = 0.8 / (6000 / 12)
    assert abs(np.mean(raw_err)) < 0.15 * spacing + 3.0 * np.std(raw_err) / np.sqrt(50)


def test_rim_wall_points_rejects_an_empty_wall() -> None:
    with pytest.raises(InputError, match="rim_wall_points needs"):
        rim_wall_points(np.zeros((5, 3)), np.zeros((0, 3)), np.zeros(3), np.array([1.0, 0, 0]), 0.2,
                        band_m=0.04, reach_m=0.01)
