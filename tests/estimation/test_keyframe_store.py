"""Compact keyframe map storage: float32 in the keyframe frame, placed in the map at finish."""

from __future__ import annotations

import numpy as np

from pipeslam.estimation.keyframe_store import Keyframe, place_map
from pipeslam.geometry import make_transform, transform_points


def _rotation(rng: np.random.Generator) -> np.ndarray:
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def test_keyframe_points_round_trip_within_float32_of_their_range():
    rng = np.random.default_rng(5)
    n_kf = 6
    # a 1 km mission's poses: the map coordinates are large, the keyframe-frame ones small
    T = make_transform(
        np.stack([_rotation(rng) for _ in range(n_kf)]), rng.uniform(-1000, 1000, (n_kf, 3))
    )
    local = [rng.uniform(-0.5, 0.5, (int(rng.integers(50, 200)), 3)) for _ in range(n_kf)]
    sigma = [rng.uniform(1e-4, 2e-3, len(p)) for p in local]
    keyframes = [
        Keyframe(k, k, 0.1 * k, p, s) for k, (p, s) in enumerate(zip(local, sigma, strict=True))
    ]
    assert all(kf.points_base.dtype == np.float32 for kf in keyframes)
    points_map, point_sigma, pose_index = place_map(keyframes, T)
    truth = np.vstack([transform_points(T[k], p) for k, p in enumerate(local)])
    assert points_map.dtype == np.float64 and points_map.shape == truth.shape
    # float32 keeps 2^-24 of the 0.5 m range: < 1e-7 m, far below any wall noise (~1e-4 m)
    assert np.max(np.linalg.norm(points_map - truth, axis=1)) < 1e-7
    assert point_sigma is not None and point_sigma.dtype == np.float32
    np.testing.assert_allclose(point_sigma, np.concatenate(sigma), rtol=1e-7)
    np.testing.assert_array_equal(pose_index, np.repeat(np.arange(n_kf), [len(p) for p in local]))
    assert all(len(kf.points_base) == 0 and kf.sigma_m is None for kf in keyframes)


def test_without_sigma_the_map_has_none():
    keyframes = [Keyframe(0, 0, 0.0, np.ones((4, 3)), None)]
    points_map, point_sigma, pose_index = place_map(keyframes, np.eye(4)[None])
    np.testing.assert_allclose(points_map, np.ones((4, 3)))
    assert point_sigma is None and pose_index.tolist() == [0, 0, 0, 0]
