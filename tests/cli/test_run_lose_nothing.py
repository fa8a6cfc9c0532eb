"""`pipeslam run` loses nothing: a map the analysis cannot use still leaves the estimate's files."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import open3d as o3d
import pytest

import pipeslam.pipeline as pipeline
from pipeslam.analysis.synthetic import make_pipe_cloud
from pipeslam.cli.app import main
from pipeslam.io.tum import read_tum
from pipeslam.types import Trajectory


def _collapsed_products():
    """A 1 m pipe squashed to 1 cm along its axis, as a baseline whose trajectory collapsed."""
    products = make_pipe_cloud(
        length_m=1.0, radius_m=0.1, density_per_cm2=0.3, seed=4
    ).to_products()
    points = products.points_map.copy()
    points[:, 0] *= 0.01
    T = products.trajectory.T_map_base.copy()
    T[:, 0, 3] *= 0.01
    traj = Trajectory(products.trajectory.t_ns, T, np.tile(np.eye(6) * 1e-6, (len(T), 1, 1)))
    return dataclasses.replace(products, points_map=points, trajectory=traj)


def test_an_unanalysable_map_still_writes_trajectory_covariance_and_map(
    shared_data: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    products = _collapsed_products()
    monkeypatch.setattr(pipeline, "estimate", lambda *_a, **_k: products)
    out = tmp_path / "run"
    code = main(["run", str(shared_data / "robot_localization" / "test2.bag"), "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1
    assert (
        f"{out}: the {products.method} map of {len(products.points_map)} points could not be analysed"
        in err
    )
    assert "0.03428 m" in err and "0.034280" not in err  # the analysis's float, rounded
    traj = read_tum(out / "trajectory.tum")
    np.testing.assert_allclose(traj.positions, products.trajectory.positions, atol=1e-9)
    with np.load(out / "covariance.npz") as z:
        np.testing.assert_allclose(z["cov"], products.trajectory.covariance)
    cloud = o3d.t.io.read_point_cloud(str(out / "map.ply"))
    np.testing.assert_array_equal(cloud.point["positions"].numpy(), products.points_map)
    assert np.all(np.isnan(cloud.point["deviation_m"].numpy()))
    report = json.loads((out / "report.json").read_text())
    assert report["analysis_error"].startswith("only 0 slices of 0.03428 m")
    assert report["poses"] == len(products.trajectory) and report["points"] == len(
        products.points_map
    )
    assert not list(out.glob(".*"))  # no temporary file left behind


def test_estimate_opens_the_mission_once(
    shared_data: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    opened: list[Path] = []
    real = pipeline.open_mission

    def counting(path, config=None):
        opened.append(Path(path))
        return real(path, config)

    monkeypatch.setattr(pipeline, "open_mission", counting)
    bag = shared_data / "robot_localization" / "test2.bag"
    products = pipeline.estimate(bag, pipeline.resolve_config(bag))
    assert len(products.trajectory) == 3060  # the sensorless path: encoder + IMU dead reckoning
    assert opened == [bag]
