"""The pieces of the cluttered-cloud search: local width, plane removal, hypotheses."""

from __future__ import annotations

import numpy as np
import pytest

from pipeslam.analysis.segmentation import find_cylinder, local_width, remove_planes
from pipeslam.cylinder import axis_frame
from pipeslam.cylinder_ransac import estimate_normals, rank_cylinder_hypotheses
from pipeslam.errors import EstimationError


def test_local_width_of_a_filled_plane_and_of_a_strip():
    rng = np.random.default_rng(0)
    half_side = 0.2
    plane = rng.uniform(0, 3.0, size=(60000, 2))
    # a filled square of side 2·half_side: 2√3·σ = its side; the edges pull the median down a little
    assert local_width(plane, half_side) == pytest.approx(2 * half_side, rel=0.06)
    strip = np.column_stack([rng.uniform(0, 3.0, 20000), rng.uniform(0, 0.1, 20000)])
    assert local_width(strip, half_side) == pytest.approx(0.1, rel=0.06)


def test_remove_planes_takes_the_floor_and_keeps_a_pole_standing_on_it():
    rng = np.random.default_rng(1)
    floor = np.column_stack([rng.uniform(-1, 1, (20000, 2)), 0.001 * rng.standard_normal(20000)])
    a = rng.uniform(0, 2 * np.pi, 5000)
    pole = np.column_stack([0.04 * np.cos(a), 0.04 * np.sin(a), rng.uniform(0, 1.0, 5000)])
    keep, planes = remove_planes(np.vstack([floor, pole]), 0.005, 0.1)
    assert len(planes) == 1
    assert abs(planes[0][2]) == pytest.approx(1.0, abs=1e-3)
    assert keep[:20000].mean() < 0.01  # the floor is gone
    assert keep[20000:].mean() > 0.97  # the pole is kept (but for its foot)


def test_remove_planes_keeps_a_pipe_lying_in_the_cloud():
    rng = np.random.default_rng(2)
    a = rng.uniform(0, 2 * np.pi, 20000)
    pipe = np.column_stack([rng.uniform(0, 3, 20000), 0.15 * np.cos(a), 0.15 * np.sin(a)])
    keep, planes = remove_planes(pipe + 0.001 * rng.standard_normal(pipe.shape), 0.005, 0.2)
    assert len(planes) == 0 and keep.all()


def test_hypotheses_are_exact_with_exact_normals():
    rng = np.random.default_rng(3)
    point, direction, radius = np.array([0.5, -1.0, 2.0]), np.array([0.2, -0.5, 1.0]), 0.3
    T = axis_frame(point, direction)
    a = rng.uniform(0, 2 * np.pi, 3000)
    local = np.column_stack([rng.uniform(-1, 1, 3000), radius * np.cos(a), radius * np.sin(a)])
    pts = local @ T[:3, :3].T + T[:3, 3]
    normals = np.column_stack([np.zeros(3000), np.cos(a), np.sin(a)]) @ T[:3, :3].T
    centres, directions, radii, scores = rank_cylinder_hypotheses(pts, normals, threshold=1e-3)
    assert np.all(np.diff(scores) >= 0)
    assert radii[0] == pytest.approx(radius, abs=1e-9)
    assert abs(directions[0] @ T[:3, 0]) == pytest.approx(1.0, abs=1e-12)
    assert np.linalg.norm(np.cross(centres[0] - point, T[:3, 0])) < 1e-9


def test_normals_of_a_plane_and_their_roughness():
    rng = np.random.default_rng(4)
    pts = np.column_stack([rng.uniform(0, 1, (3000, 2)), 0.002 * rng.standard_normal(3000)])
    normals, roughness = estimate_normals(pts, k=30)
    assert np.median(np.abs(normals[:, 2])) > 0.99
    assert np.median(roughness) == pytest.approx(0.002, rel=0.15)  # a k = 30 fit absorbs a little


def test_no_cylinder_in_a_plane_alone():
    rng = np.random.default_rng(5)
    floor = np.column_stack([rng.uniform(-1, 1, (5000, 2)), 0.001 * rng.standard_normal(5000)])
    with pytest.raises(EstimationError, match="fewer than 10 points remain after removing"):
        find_cylinder(floor, radius_range=(0.01, 0.1))
