"""`pipeslam run` end to end on a real recording, and its failures."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from evo.tools.file_interface import read_tum_trajectory_file

from pipeslam.cli.app import main


def test_run_on_a_real_wheeled_robot_bag_writes_an_evo_readable_trajectory(
    shared_data: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    code = main(["run", str(shared_data / "robot_localization" / "test2.bag"), "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    traj = read_tum_trajectory_file(str(out / "trajectory.tum"))
    assert traj.num_poses == 3060  # one pose per wheel-odometry message
    np.testing.assert_allclose(traj.positions_xyz[0], 0.0, atol=1e-9)
    # The peer's EKF ends at (1.0206, 3.4292, 0.7419) ± 0.1383 m in its odom frame,
    # whose yaw differs from pipeslam's map frame (first pose at yaw 0): compare the
    # yaw-invariant parts, horizontal distance from the start and height.
    end = traj.positions_xyz[-1]
    assert np.hypot(end[0], end[1]) == pytest.approx(np.hypot(1.0206, 3.4292), abs=0.1383)
    assert end[2] == pytest.approx(0.7419, abs=0.1383)
    resolved = yaml.safe_load((out / "config.yaml").read_text())
    assert resolved["encoder"]["ticks_per_m"] == 12026.25
    assert not list(out.glob(".*"))  # no temporary files left behind


def test_run_with_an_override_records_it_in_the_resolved_config(shared_data: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    assert main(["run", str(shared_data / "robot_localization" / "test2.bag"), "--out", str(out),
                 "--set", "estimator.online_lag_m=2.5"]) == 0
    assert yaml.safe_load((out / "config.yaml").read_text())["estimator"]["online_lag_m"] == 2.5


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--mode", "sideways"], "--mode 'sideways': expected batch or online"),
        (["--method", "magic"], "--method 'magic': expected one of"),
        (["--set", "estimator.lagg=1"], "estimator.lagg: unknown key"),
    ],
)
def test_bad_usage_is_one_line_and_exit_2(
    shared_data: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], message: str
) -> None:
    code = main(["run", str(shared_data / "robot_localization" / "test2.bag"), "--out", str(tmp_path), *args])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert message in err
    assert len(err.splitlines()) == 1


def test_existing_outputs_survive_a_failed_run(shared_data: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    assert main(["run", str(shared_data / "robot_localization" / "test2.bag"), "--out", str(out)]) == 0
    before = (out / "trajectory.tum").read_bytes()
    bogus = tmp_path / "not_a_bag.bag"
    bogus.write_bytes(b"this is not a rosbag")
    assert main(["run", str(bogus), "--out", str(out)]) == 2
    assert (out / "trajectory.tum").read_bytes() == before
