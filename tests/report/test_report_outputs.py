"""Run outputs: the contract's files, their content, atomic writing and `pipeslam report DIR`."""

from __future__ import annotations

import csv
import json
import re

import laspy
import numpy as np
import open3d as o3d
import pytest

from pipeslam.analysis import analyze
from pipeslam.analysis.synthetic import SyntheticDefect, make_pipe_cloud
from pipeslam.cli.app import main
from pipeslam.config import PipeslamConfig, load_config
from pipeslam.errors import ConfigError, InputError
from pipeslam.io.tum import read_tum
from pipeslam.report import html as report_html
from pipeslam.report import rebuild_report, write_run_outputs
from pipeslam.report.clouds import deviation_colors
from pipeslam.report.html import SECTION_IDS

CONTRACT_FILES = (
    "report.json",
    "trajectory.tum",
    "covariance.npz",
    "map.ply",
    "profile.csv",
    "report.html",
)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    pipe = make_pipe_cloud(
        length_m=4.0,
        radius_m=0.15,
        density_per_cm2=1.0,
        seed=21,
        defects=[
            SyntheticDefect("dent", 1.5, 90.0, 0.01, 0.25, 45.0),
            SyntheticDefect("obstacle", 2.6, 200.0, 0.03, 0.08, 25.0),
        ],
    )
    products = pipe.to_products()
    products.notes.append("synthetic run for the report tests")
    config = load_config(overrides=["report.extra_cloud_formats=[pcd, las]"])
    analysis = analyze(products, config)
    out = tmp_path_factory.mktemp("run")
    paths = write_run_outputs(out, products, analysis, config)
    return out, paths, products, analysis


def test_every_contract_file_is_written_and_nothing_temporary_is_left(run):
    out, paths, _, _ = run
    for name in (
        *CONTRACT_FILES,
        "centerline.csv",
        "keyframes.npz",
        "wall.npz",
        "config.yaml",
        "map.pcd",
        "map.las",
    ):
        assert (out / name).is_file() and (out / name) in paths
    assert [p.name for p in out.iterdir() if p.name.startswith(".")] == []


def test_report_json_holds_the_contract_schema(run):
    out, _, products, analysis = run
    r = json.loads((out / "report.json").read_text())
    assert set(r["diameter"]) >= {"value_m", "sigma_m", "precision_2sigma_m"}
    assert r["diameter"]["precision_2sigma_m"] == pytest.approx(2 * r["diameter"]["sigma_m"])
    assert r["diameter"]["value_m"] == pytest.approx(0.30, abs=5e-4)
    assert r["rmse_m"] == pytest.approx(analysis.rmse_m)
    assert r["poses"] == len(products.trajectory) and r["mode"] == "batch"
    assert r["distance_m"] == pytest.approx(products.trajectory.distance_m)
    for seg in r["segments"]:
        assert {"start_m", "end_m", "kind", "diameter_m", "sigma_m", "ovality"} <= set(seg)
    kinds = sorted(a["kind"] for a in r["anomalies"])
    assert kinds == ["dent", "obstacle"]
    for a in r["anomalies"]:
        assert {"kind", "chainage_m", "clock_deg", "depth_m", "length_m"} <= set(a)
    assert r["notes"][0] == "synthetic run for the report tests"
    assert any(
        "point_pose_index" in n for n in r["notes"][1:]
    )  # the analysis says what it could not do


def test_profile_csv_has_the_contract_columns_first(run):
    out, _, _, analysis = run
    with open(out / "profile.csv") as fh:
        rows = list(csv.reader(fh))
    assert rows[0][:6] == [
        "chainage_m",
        "diameter_m",
        "diameter_sigma_m",
        "ovality",
        "min_diameter_m",
        "max_diameter_m",
    ]
    assert len(rows) - 1 == len(analysis.profile.chainage_m)
    good = [r for r in rows[1:] if r[1]]
    assert float(np.median([float(r[1]) for r in good])) == pytest.approx(0.30, abs=5e-4)


def test_trajectory_covariance_and_clouds_read_back(run):
    out, _, products, analysis = run
    traj = read_tum(out / "trajectory.tum")
    np.testing.assert_array_equal(traj.t_ns, products.trajectory.t_ns)
    np.testing.assert_allclose(traj.T_map_base, products.trajectory.T_map_base, atol=1e-6)
    with np.load(out / "covariance.npz") as z:
        assert z["t"].shape == (len(traj),) and z["cov"].shape == (len(traj), 6, 6)
        np.testing.assert_allclose(z["cov"], products.trajectory.covariance)
        assert z["t"][1] - z["t"][0] == pytest.approx(0.1)
    cloud = o3d.io.read_point_cloud(str(out / "map.ply"))
    np.testing.assert_allclose(np.asarray(cloud.points), products.points_map)
    header = (out / "map.ply").read_bytes()[:400].decode("ascii", "replace")
    assert "property float deviation_m" in header
    las = laspy.read(out / "map.las")
    np.testing.assert_allclose(las.deviation_m, analysis.deviation_m, atol=1e-6)
    np.testing.assert_allclose(
        np.column_stack([las.x, las.y, las.z]), products.points_map, atol=1e-4
    )
    assert b"FIELDS x y z deviation_m rgb" in (out / "map.pcd").read_bytes()[:300]
    pcd = o3d.io.read_point_cloud(str(out / "map.pcd"))
    np.testing.assert_allclose(np.asarray(pcd.points), products.points_map, atol=1e-5)  # float32
    np.testing.assert_allclose(np.asarray(pcd.colors), np.asarray(cloud.colors), atol=1e-6)


def test_colours_perceptual_by_default_and_thesis_scheme_on_request():
    dev = np.array([0.0, -0.05, 0.015, 0.05, np.nan])
    thesis = deviation_colors(dev, "thesis", 0.02)
    np.testing.assert_array_equal(
        thesis, [[0, 170, 0], [0, 70, 255], [255, 215, 0], [220, 0, 0], [0, 0, 0]]
    )
    cividis = deviation_colors(np.array([-1.0, 0.0, 1.0]), "cividis", 0.02)
    assert cividis[0].sum() < cividis[1].sum() < cividis[2].sum()  # monotone lightness
    with pytest.raises(ConfigError, match=r"report\.colormap: unknown colour map 'nope'"):
        deviation_colors(dev, "nope", 0.02)


def _section_ids(path):
    return re.findall(r'<section id="([a-z]+)">', path.read_text())


def test_report_rebuilds_from_the_run_files_alone(run):
    out, _, _, _ = run
    before = _section_ids(out / "report.html")
    assert tuple(before) == SECTION_IDS
    (out / "report.html").unlink()
    assert main(["report", str(out)]) == 0
    assert _section_ids(out / "report.html") == before
    text = (out / "report.html").read_text()
    assert "http://" not in text and "https://" not in text
    images = re.findall(r'<img alt="([a-z]+)" src="data:image/png;base64,', text)
    assert images == ["plan", "profile", "wall", "sections", "precision"]


def test_a_failed_render_leaves_the_previous_report(run, monkeypatch):
    out, _, _, _ = run
    previous = (out / "report.html").read_bytes()

    def broken(*_args, **_kwargs):
        raise RuntimeError("plot failed")

    monkeypatch.setattr(report_html.plots, "plot_wall", broken)
    with pytest.raises(RuntimeError, match="plot failed"):
        rebuild_report(out)
    assert (out / "report.html").read_bytes() == previous


def test_report_of_a_folder_that_is_not_a_run(tmp_path, capsys):
    (tmp_path / "report.json").write_text("{}")
    with pytest.raises(
        InputError, match=r"profile\.csv: missing; .* is not a finished pipeslam run"
    ):
        rebuild_report(tmp_path)
    assert main(["report", str(tmp_path / "nowhere")]) == 2
    assert "nowhere: not a directory" in capsys.readouterr().err


def test_runs_without_covariance_still_report(tmp_path):
    pipe = make_pipe_cloud(length_m=3.0, radius_m=0.12, density_per_cm2=0.8, seed=22)
    products = pipe.to_products()
    products.trajectory.covariance = None
    config = PipeslamConfig()
    write_run_outputs(tmp_path, products, analyze(products, config), config)
    with np.load(tmp_path / "covariance.npz") as z:
        assert np.isnan(z["cov"]).all()
    assert "no pose covariance" in (tmp_path / "report.html").read_text()


@pytest.mark.parametrize("scheme", ["cividis", "thesis"])
def test_clouds_streamed_in_chunks_hold_every_point_once(tmp_path, monkeypatch, scheme):
    """Chunks of 1000 (a partial last one): the files equal one written from whole arrays."""
    from pipeslam.report import clouds

    rng = np.random.default_rng(5)
    points = rng.normal(size=(2500, 3)) * [300.0, 1.0, 1.0]  # far from the origin along x
    dev = (rng.normal(size=2500) * 0.02).astype(np.float32)
    dev[::97] = np.nan
    whole = deviation_colors(dev, scheme, 0.02)
    colour = clouds.colouring(scheme, 0.02)
    np.testing.assert_array_equal(colour(dev), whole)
    for name in ("ply", "pcd", "las"):
        write = getattr(clouds, f"write_{name}")
        write(tmp_path / f"whole.{name}", points, dev, whole)  # one chunk: the whole map
        monkeypatch.setattr(clouds, "_CHUNK", 1000)
        write(tmp_path / f"chunked.{name}", points, dev, colour)
        monkeypatch.setattr(clouds, "_CHUNK", 1 << 20)
        if name != "las":  # LAS headers carry a creation date: compared by content below
            chunked = (tmp_path / f"chunked.{name}").read_bytes()
            assert chunked == (tmp_path / f"whole.{name}").read_bytes()
    ply = o3d.t.io.read_point_cloud(str(tmp_path / "chunked.ply"))
    np.testing.assert_array_equal(ply.point["positions"].numpy(), points)  # float64 kept
    np.testing.assert_array_equal(ply.point["deviation_m"].numpy()[:, 0], dev)
    las = laspy.read(tmp_path / "chunked.las")
    np.testing.assert_allclose(np.column_stack([las.x, las.y, las.z]), points, atol=5.1e-5)
    np.testing.assert_array_equal(np.asarray(las.deviation_m), dev)
    np.testing.assert_array_equal(np.column_stack([las.red, las.green, las.blue]) // 257, whole)
