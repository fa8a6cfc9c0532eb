"""Scan preprocessing: Livox tags, range gate, statistical outliers, voxels."""

from __future__ import annotations

import numpy as np
import open3d as o3d
import pytest

from pipeslam.config import PipeslamConfig, load_config
from pipeslam.errors import InputError
from pipeslam.frontend.lidar_preprocess import (
    isolated_outlier_mask,
    preprocess_scan,
    statistical_outlier_mask,
    tag_mask,
    voxel_downsample,
    voxel_downsample_indexed,
    voxel_reduce,
)
from pipeslam.types import LidarScan


def test_tag_mask_reads_only_bits_1_0():
    tags = np.array([0b00, 0b01, 0b10, 0b11, 0b0100, 0b0101, 0b110000], dtype=np.uint8)
    np.testing.assert_array_equal(tag_mask(tags, (0,), 7), [1, 0, 0, 0, 1, 0, 1])
    np.testing.assert_array_equal(tag_mask(tags, (0, 1), 7), [1, 1, 0, 0, 1, 1, 1])
    assert tag_mask(None, (0,), 3).all()


def test_statistical_outliers_match_open3d_on_a_noisy_plane():
    rng = np.random.default_rng(7)
    plane = np.column_stack([rng.uniform(0, 1, (3000, 2)), rng.normal(0, 0.002, 3000)])
    outliers = rng.uniform([0, 0, 0.2], [1, 1, 0.6], (60, 3))
    pts = np.vstack([plane, outliers])
    ours = statistical_outlier_mask(pts, neighbors=16, std_ratio=3.0)
    assert not ours[3000:].any()  # every isolated point goes
    assert ours[:3000].mean() > 0.99  # and the wall stays
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    _, kept = pcd.remove_statistical_outlier(nb_neighbors=16, std_ratio=3.0)
    theirs = np.zeros(len(pts), bool)
    theirs[kept] = True
    assert np.mean(ours == theirs) > 0.99


def test_preprocess_applies_tag_range_and_outliers():
    rng = np.random.default_rng(3)
    n = 2000
    direction = rng.normal(size=(n, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    ranges = rng.uniform(0.5, 10.0, n)
    points = direction * ranges[:, None]
    tags = np.where(rng.uniform(size=n) < 0.1, 0b11, 0).astype(np.uint8)
    scan = LidarScan(
        t_ns=10**9, points=points, point_offset_ns=np.arange(n, dtype=np.int64), tag=tags
    )
    config = load_config(
        overrides=[
            "lidar.min_range_m=1.0",
            "lidar.max_range_m=8.0",
            "frontend.lidar.sor_enabled=false",
        ]
    )
    clean = preprocess_scan(scan, config)
    expected = (tags == 0) & (ranges >= 1.0) & (ranges <= 8.0)
    np.testing.assert_allclose(clean.points_lidar, points[expected])
    np.testing.assert_array_equal(clean.point_t_ns, 10**9 + np.flatnonzero(expected))
    assert clean.dropped == {
        "tag": int((tags != 0).sum()),
        "range": int(((tags == 0) & ~expected).sum()),
        "outlier": 0,
    }


def test_decimation_thins_dense_scans_to_about_max_points_and_leaves_sparse_ones():
    rng = np.random.default_rng(11)
    n = 20_000
    points = rng.uniform(-5.0, 5.0, (n, 3))
    tags = np.where(rng.uniform(size=n) < 0.2, 0b01, 0).astype(np.uint8)
    scan = LidarScan(t_ns=7, points=points, point_offset_ns=np.arange(n, dtype=np.int64), tag=tags)
    config = load_config(overrides=["lidar.min_range_m=0.0", "lidar.max_range_m=100.0"])
    full = preprocess_scan(scan, config, outliers=False)
    part = preprocess_scan(scan, config, outliers=False, max_points=5000)
    m, p = len(full.points_lidar), 5000 / len(full.points_lidar)
    assert abs(len(part.points_lidar) - 5000) < 5.0 * np.sqrt(m * p * (1 - p))  # binomial
    assert part.dropped["decimate"] == m - len(part.points_lidar)
    assert part.dropped["tag"] == full.dropped["tag"]
    # a subset of the same points with their own times, the same draw on every call
    kept = np.searchsorted(full.point_t_ns, part.point_t_ns)
    np.testing.assert_array_equal(full.points_lidar[kept], part.points_lidar)
    again = preprocess_scan(scan, config, outliers=False, max_points=5000)
    np.testing.assert_array_equal(again.point_t_ns, part.point_t_ns)
    sparse = preprocess_scan(scan, config, outliers=False, max_points=m)
    assert len(sparse.points_lidar) == m and "decimate" not in sparse.dropped
    with pytest.raises(InputError, match=r"max_points must be >= 0, got -1"):
        preprocess_scan(scan, config, max_points=-1)


def test_preprocess_names_the_bad_scan():
    scan = LidarScan(t_ns=5, points=np.zeros((4, 3)), point_offset_ns=np.zeros(3, dtype=np.int64))
    with pytest.raises(
        InputError, match=r"t_ns=5: point_offset_ns has shape \(3,\), expected \(4,\)"
    ):
        preprocess_scan(scan, PipeslamConfig())


def test_voxel_centroids():
    pts = np.array([[0.01, 0.01, 0.01], [0.03, 0.03, 0.03], [0.11, 0.0, 0.0]])
    centroids, inverse = voxel_downsample_indexed(pts, 0.1)
    assert len(centroids) == 2
    np.testing.assert_allclose(centroids[inverse[0]], [0.02, 0.02, 0.02])
    np.testing.assert_allclose(centroids[inverse[2]], [0.11, 0.0, 0.0])
    np.testing.assert_array_equal(voxel_downsample(pts, 0.0), pts)


def test_voxel_reduce_matches_the_centroids_and_draws_each_member_alike():
    rng = np.random.default_rng(11)
    pts = rng.uniform(0.0, 0.2, (4000, 3))
    centroids, inverse = voxel_downsample_indexed(pts, 0.05)
    grid = voxel_reduce(pts, 0.05, seed=1)
    np.testing.assert_allclose(grid.centroids, centroids, atol=1e-12)
    np.testing.assert_array_equal(grid.inverse, inverse)
    np.testing.assert_array_equal(grid.counts, np.bincount(inverse))
    np.testing.assert_array_equal(grid.inverse[grid.pick], np.arange(len(centroids)))
    # over many seeds each of a voxel's members is picked with probability 1 / count
    voxel = int(np.argmax(grid.counts))
    members = np.flatnonzero(inverse == voxel)
    picks = np.array([voxel_reduce(pts, 0.05, seed=s).pick[voxel] for s in range(1000)])
    share = np.array([(picks == m).mean() for m in members])
    expected = 1.0 / len(members)
    assert np.all(np.abs(share - expected) < 5.0 * np.sqrt(expected * (1 - expected) / 1000))


def test_isolated_outliers_go_and_surfaces_stay():
    rng = np.random.default_rng(5)
    plane = np.column_stack([rng.uniform(0, 1, (3000, 2)), rng.normal(0, 0.002, 3000)])
    outliers = rng.uniform([0, 0, 0.2], [1, 1, 0.6], (60, 3))
    pts = np.vstack([plane, outliers])
    counts = np.concatenate([rng.integers(1, 4, 3000), np.ones(60, dtype=np.int64)])
    keep = isolated_outlier_mask(pts, counts, 16, 3.0, cell_m=0.02, sample=1000, seed=2)
    assert not keep[3000:].any()
    assert keep[:3000].mean() > 0.99
    assert keep[:3000][counts[:3000] > 1].all()  # a voxel of two returns is never judged
    # a pair of returns 1 cm apart in mid-air shares a cell: surface, not judged
    pair = np.array([[0.5, 0.5, 0.405], [0.5, 0.5, 0.415]])
    with_pair = isolated_outlier_mask(
        np.vstack([pts, pair]), np.append(counts, [1, 1]), 16, 3.0, cell_m=0.02, seed=2
    )
    assert with_pair[-2:].all()
    np.testing.assert_array_equal(with_pair[:-2], keep)


def test_voxel_reduce_names_bad_input():
    with pytest.raises(
        InputError, match=r"voxel_reduce: expected \(N > 0, 3\) points, got \(4, 2\)"
    ):
        voxel_reduce(np.zeros((4, 2)), 0.1, seed=0)
