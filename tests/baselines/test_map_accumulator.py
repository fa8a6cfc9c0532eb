"""The baselines' map cloud: one point per voxel over all poses, its mean and its last pose."""

from __future__ import annotations

import numpy as np

from pipeslam.baselines.common import MapAccumulator
from pipeslam.geometry import make_transform


def test_poses_seeing_the_same_voxels_merge_into_their_weighted_mean_and_last_pose():
    voxel = 0.1
    centres = (np.array([[0, 0, 0], [3, 0, 0], [0, 5, 0]]) + 0.5) * voxel  # three voxels' centres
    rng = np.random.default_rng(4)
    cloud = MapAccumulator(voxel, compact_points=4)  # merges after the second pose already
    seen = []
    for pose in range(4):  # each pose sees each voxel once (one point each); pose 3 misses one
        shift = rng.uniform(-0.3, 0.3, 3) * voxel
        points_frame = centres + shift - [1.0, 2.0, 0.0]
        cloud.add(pose, make_transform(np.eye(3), [1.0, 2.0, 0.0]), points_frame[: 3 - (pose == 3)])
        seen.append(centres + shift)
    points, index = cloud.result()
    assert len(points) == 3
    order = np.argsort(points[:, 0] + 10 * points[:, 1])
    expected = [np.mean([s[k] for s in seen[: 4 if k < 2 else 3]], axis=0) for k in range(3)]
    np.testing.assert_allclose(points[order], expected, atol=1e-12)
    np.testing.assert_array_equal(index[order], [3, 3, 2])  # the last pose seeing each voxel


def test_an_empty_map_is_empty():
    points, index = MapAccumulator(0.05).result()
    assert points.shape == (0, 3) and index.shape == (0,)
