"""Cloud readers: every format round-trips the coordinates; bad files raise InputError."""

from __future__ import annotations

import laspy
import numpy as np
import open3d as o3d
import pytest
from shared_paths import REAL_DATA

from pipeslam.errors import InputError
from pipeslam.io.clouds import load_cloud, read_cloud

MUG = REAL_DATA / "pcl" / "table_scene_mug_stereo_textured.pcd"


@pytest.fixture
def points():
    return np.random.default_rng(0).uniform(-5, 5, size=(200, 3))


@pytest.mark.parametrize(
    ("suffix", "options"),
    [
        (".ply", {"write_ascii": False}),
        (".ply", {"write_ascii": True}),
        (".pcd", {"write_ascii": True}),
        (".pcd", {"write_ascii": False, "compressed": False}),
        (".pcd", {"write_ascii": False, "compressed": True}),
    ],
)
def test_open3d_formats_round_trip(tmp_path, points, suffix, options):
    cloud = o3d.t.geometry.PointCloud(o3d.core.Tensor(points))
    cloud.point["intensity"] = o3d.core.Tensor(np.arange(len(points), dtype=np.float32)[:, None])
    path = tmp_path / f"cloud{suffix}"
    assert o3d.t.io.write_point_cloud(str(path), cloud, **options)
    xyz, attributes = read_cloud(path)
    assert xyz.dtype == np.float64 and xyz.shape == points.shape
    np.testing.assert_allclose(xyz, points, atol=1e-5)
    np.testing.assert_array_equal(attributes["intensity"], np.arange(len(points)))


@pytest.mark.parametrize("suffix", [".las", ".laz"])
def test_las_and_laz_round_trip(tmp_path, points, suffix):
    las = laspy.create(point_format=1, file_version="1.2")
    las.header.scales = [1e-4] * 3
    las.header.offsets = [0.0] * 3
    las.x, las.y, las.z = points.T
    las.intensity = np.arange(len(points), dtype=np.uint16)
    path = tmp_path / f"cloud{suffix}"
    las.write(path)
    xyz, attributes = read_cloud(path)
    np.testing.assert_allclose(xyz, points, atol=1e-4)
    np.testing.assert_array_equal(attributes["intensity"], np.arange(len(points)))


@pytest.mark.parametrize(
    ("suffix", "text"),
    [
        (".xyz", "{x} {y} {z}"),
        (".txt", "{x}\t{y}  {z} 7"),
        (".csv", "{x},{y},{z}"),
    ],
)
def test_text_formats(tmp_path, points, suffix, text):
    lines = ["# exported by hand", *(text.format(x=x, y=y, z=z) for x, y, z in points)]
    path = tmp_path / f"cloud{suffix}"
    path.write_text("\n".join(lines) + "\n")
    xyz, _ = read_cloud(path)
    np.testing.assert_allclose(xyz, points, rtol=1e-12)


def test_csv_header_names_the_columns_and_nan_rows_are_dropped(tmp_path, points):
    rows = [f"{i},{z},{x},{y}" for i, (x, y, z) in enumerate(points)]
    rows[5] = "5,nan,1,2"
    rows[9] = "9,1,inf,2"
    (tmp_path / "c.csv").write_text("intensity,z,x,y\n" + "\n".join(rows) + "\n")
    cloud = load_cloud(tmp_path / "c.csv")
    keep = np.ones(len(points), bool)
    keep[[5, 9]] = False
    assert cloud.n_dropped == 2
    np.testing.assert_allclose(cloud.points, points[keep], rtol=1e-12)
    np.testing.assert_array_equal(cloud.attributes["intensity"], np.flatnonzero(keep))


def test_real_binary_compressed_organised_pcd_drops_its_nan_pixels():
    header = MUG.read_bytes()[:400].decode("ascii", "replace")
    width = int(header.split("WIDTH ")[1].split()[0])
    height = int(header.split("HEIGHT ")[1].split()[0])
    cloud = load_cloud(MUG)
    assert len(cloud.points) + cloud.n_dropped == width * height
    assert 0 < cloud.n_dropped < width * height
    assert np.isfinite(cloud.points).all()
    assert cloud.attributes["colors"].shape == (len(cloud.points), 3)


def test_errors_name_the_file(tmp_path):
    with pytest.raises(InputError, match=r"missing\.pcd: no such cloud file"):
        read_cloud(tmp_path / "missing.pcd")
    (tmp_path / "cloud.obj").write_text("v 0 0 0\n")
    with pytest.raises(InputError, match=r"cloud\.obj: unknown cloud extension '\.obj'"):
        read_cloud(tmp_path / "cloud.obj")
    (tmp_path / "empty.xyz").write_text("# nothing\n")
    with pytest.raises(InputError, match=r"empty\.xyz: the cloud holds no point"):
        read_cloud(tmp_path / "empty.xyz")
    (tmp_path / "nan.xyz").write_text("nan 0 0\n1 inf 0\n")
    with pytest.raises(InputError, match=r"nan\.xyz: the cloud holds no finite point"):
        read_cloud(tmp_path / "nan.xyz")
    (tmp_path / "two.csv").write_text("1,2\n3,4\n")
    with pytest.raises(InputError, match=r"two\.csv: expected at least 3 numeric columns"):
        read_cloud(tmp_path / "two.csv")
    (tmp_path / "bad.ply").write_text("not a ply file\n")
    with pytest.raises(InputError, match=r"bad\.ply: "):
        read_cloud(tmp_path / "bad.ply")
    (tmp_path / "bad.las").write_bytes(b"LASF" + b"\0" * 20)
    with pytest.raises(InputError, match=r"bad\.las: cannot read the LAS/LAZ cloud"):
        read_cloud(tmp_path / "bad.las")
