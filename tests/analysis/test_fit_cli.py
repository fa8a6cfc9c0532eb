"""`pipeslam fit` on real scans (PCL's mug and lamp post) and on synthetic clouds."""

from __future__ import annotations

import json

import numpy as np
import open3d as o3d
import pytest
from shared_paths import REAL_DATA

from pipeslam.cli.app import main
from pipeslam.cylinder import axis_frame, cylinder_residuals
from pipeslam.io.clouds import read_cloud

REAL = REAL_DATA / "pcl"
MUG = REAL / "table_scene_mug_stereo_textured.pcd"
LAMPPOST = REAL / "lamppost.pcd"
# PCL's cylinder-segmentation tutorial on the mug file (the shared data README)
PCL_RADIUS = 0.0396354
PCL_POINT = np.array([0.0452105, 0.0924601, 0.790215])
PCL_AXIS = np.array([0.20495, -0.721649, -0.661225]) / np.linalg.norm(
    [0.20495, -0.721649, -0.661225]
)


def angle_deg(a, b):
    return np.degrees(
        np.arccos(min(1.0, abs(np.dot(a, b)) / np.linalg.norm(a) / np.linalg.norm(b)))
    )


def run_fit(tmp_path, *args):
    out = tmp_path / "fit.json"
    code = main(["fit", *map(str, args), "--out", str(out)])
    assert code == 0
    return json.loads(out.read_text())


@pytest.fixture(scope="module")
def mug(tmp_path_factory):
    return run_fit(tmp_path_factory.mktemp("mug"), MUG, "--radius-range", "0", "0.1")


def test_mug_radius_and_precision_fields(mug):
    assert mug["method"] == "robust-lm"
    assert abs(mug["radius_m"] - PCL_RADIUS) < 1e-3
    assert mug["diameter"]["value_m"] == pytest.approx(2 * mug["radius_m"])
    assert mug["diameter"]["precision_2sigma_m"] == pytest.approx(4 * mug["radius_sigma_m"])
    assert 0 < mug["sigma0_m"] < 3e-3  # a stereo scan at 0.8 m: about a millimetre
    assert mug["points_dropped_nonfinite"] > 0  # the organised scan's NaN pixels
    assert mug["planes_removed"] >= 1
    assert 0.5 * mug["points_used"] < mug["inliers"] <= mug["points_used"]
    assert mug["converged"]


def test_mug_axis_is_the_table_normal_and_fits_better_than_pcls(mug):
    """The mug stands on the table: its axis is the table's normal.

    PCL's tutorial axis is 14° off that normal; on the points PCL's own cylinder
    selects, pipeslam's cylinder has the smaller residuals, so the 2° agreement
    with PCL's direction the brief asked for is not what the data support.
    """
    points, _ = read_cloud(MUG)
    near = points[np.linalg.norm(points - PCL_POINT, axis=1) < 0.25]
    around = near[np.linalg.norm(np.cross(near - PCL_POINT, PCL_AXIS), axis=1) > 0.07]
    o3d.utility.random.seed(0)
    plane, _ = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(around)).segment_plane(
        0.003, 3, 1000
    )
    axis = np.asarray(mug["axis"]["direction"])
    point = np.asarray(mug["axis"]["point"])
    assert angle_deg(axis, plane[:3]) < 2.0
    pcl_selected = near[np.abs(cylinder_residuals(near, PCL_POINT, PCL_AXIS, PCL_RADIUS)) < 5e-3]
    ours = np.abs(cylinder_residuals(pcl_selected, point, axis, mug["radius_m"]))
    theirs = np.abs(cylinder_residuals(pcl_selected, PCL_POINT, PCL_AXIS, PCL_RADIUS))
    assert np.median(ours) < np.median(theirs)
    # the two axes still cross the mug: PCL's axis point is within 15 mm of ours
    assert np.linalg.norm(np.cross(PCL_POINT - point, axis)) < 0.015


@pytest.mark.parametrize("radius_range", [None, ("0", "0.1"), ("0", "0.2")])
def test_lamppost_radius(tmp_path, radius_range):
    """A tapered pole (about 6 cm at the foot, 3 cm at the top): about 4.4 cm overall."""
    args = [LAMPPOST] if radius_range is None else [LAMPPOST, "--radius-range", *radius_range]
    result = run_fit(tmp_path, *args)
    assert abs(result["radius_m"] - 0.044) < 5e-3
    assert angle_deg(result["axis"]["direction"], [0, 0, 1]) < 5.0  # a standing post


def synthetic_scene(rng, point, direction, radius):
    """A noisy cylinder standing on a large plane, with 20 % clutter, as a PLY."""
    T = axis_frame(point, direction)
    t = rng.uniform(0.0, 0.3, 4000)
    a = rng.uniform(0.0, 2 * np.pi, 4000)
    r = radius + 0.0005 * rng.standard_normal(4000)
    cyl = np.column_stack([t, r * np.cos(a), r * np.sin(a)]) @ T[:3, :3].T + T[:3, 3]
    floor = np.column_stack(
        [rng.uniform(-0.6, 0.6, (12000, 2)), 0.0005 * rng.standard_normal(12000)]
    )
    floor = floor @ T[:3, [1, 2, 0]].T + T[:3, 3]
    clutter = T[:3, 3] + rng.uniform(-0.4, 0.4, (1000, 3)) + 0.2 * T[:3, 0]
    return np.vstack([cyl, floor, clutter])


def test_synthetic_cylinder_on_a_plane_with_clutter(tmp_path):
    rng = np.random.default_rng(12)
    point, direction, radius = np.array([0.3, -0.2, 1.1]), np.array([0.1, 0.9, 0.4]), 0.05
    path = tmp_path / "scene.ply"
    cloud = o3d.t.geometry.PointCloud(
        o3d.core.Tensor(synthetic_scene(rng, point, direction, radius))
    )
    o3d.t.io.write_point_cloud(str(path), cloud)
    result = run_fit(tmp_path, path, "--radius-range", "0.01", "0.1")
    assert result["radius_m"] == pytest.approx(radius, abs=3e-4)
    assert angle_deg(result["axis"]["direction"], direction) < 1.0
    d = direction / np.linalg.norm(direction)
    assert np.linalg.norm(np.cross(np.asarray(result["axis"]["point"]) - point, d)) < 1e-3
    assert result["planes_removed"] >= 1


def test_stdout_json_and_paper_method(tmp_path, capsys):
    rng = np.random.default_rng(1)
    T = axis_frame([0, 0, 0], [1, 0.05, 0])
    a = rng.uniform(0, 2 * np.pi, 600)
    r = 0.15 + 0.001 * rng.standard_normal(600)
    pts = np.column_stack([rng.uniform(0, 2, 600), r * np.cos(a), r * np.sin(a)]) @ T[:3, :3].T
    path = tmp_path / "pipe.csv"
    np.savetxt(path, pts, delimiter=",", header="x,y,z", comments="")
    assert main(["fit", str(path), "--paper"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["method"] == "paper-lm"
    e = cylinder_residuals(
        pts, result["axis"]["point"], result["axis"]["direction"], result["radius_m"]
    )
    assert result["sigma0_m"] == pytest.approx(np.sqrt(np.sum(e**2) / (len(pts) - 5)), rel=1e-9)
    assert result["inliers"] == len(pts)


def test_bad_input_exits_2_with_one_line(tmp_path, capsys):
    assert main(["fit", str(tmp_path / "none.pcd")]) == 2
    assert "none.pcd: no such cloud file" in capsys.readouterr().err
    assert main(["fit", str(LAMPPOST), "--radius-range", "0.2", "0.1"]) == 2
    assert "radius range must satisfy 0 <= min < max" in capsys.readouterr().err
