"""CSV log folders: round trip, comments and header lines, closed-form orientation, bad rows."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from io_mission_factory import mission_messages

from pipeslam.config import load_config
from pipeslam.errors import InputError
from pipeslam.geometry import matrix_from_quaternion
from pipeslam.io import open_mission, write_mission
from pipeslam.types import ImuSample, Message, Role


def _loggable(seed: int) -> list[Message]:
    return [
        m
        for m in mission_messages(seed, with_lidar=False)
        if not (isinstance(m.record, ImuSample) and m.record.orientation_xyzw is None)
    ]


def test_log_folder_round_trip(tmp_path: Path) -> None:
    folder = tmp_path / "logs"
    write_mission(folder, "logs", _loggable(5), ticks_per_m=1000.0)
    assert sorted(p.name for p in folder.iterdir()) == ["encoder.csv", "imu.csv", "ring.csv"]
    config = load_config(overrides=["encoder.ticks_per_m=1000.0"])
    with open_mission(folder, config) as mission:
        assert mission.kind == "logs"
        assert {s.topic: (s.role, s.count) for s in mission.streams} == {
            "ring.csv": (Role.RING, 5),
            "encoder.csv": (Role.ENCODER, 5),
            "imu.csv": (Role.IMU, 4),
        }
        got = list(mission.messages())
    expected = _loggable(5)
    assert [(m.topic, m.t_ns) for m in got] == [(f"{e.role.value}.csv", e.t_ns) for e in expected]
    for g, e in zip(got, expected, strict=True):
        if e.role is Role.RING:
            np.testing.assert_array_equal(g.record.radii_px, e.record.radii_px)  # type: ignore[union-attr]
            np.testing.assert_allclose(g.record.angles_rad, e.record.angles_rad, atol=1e-15)  # type: ignore[union-attr]
        elif e.role is Role.ENCODER:
            # ticks quantise the distance to 1/ticks_per_m
            assert g.record.distance_m == pytest.approx(e.record.distance_m, abs=0.5e-3 + 1e-12)  # type: ignore[union-attr]
        else:
            R_got = matrix_from_quaternion(g.record.orientation_xyzw)  # type: ignore[union-attr]
            R_exp = matrix_from_quaternion(e.record.orientation_xyzw)  # type: ignore[union-attr]
            np.testing.assert_allclose(R_got, R_exp, atol=1e-12)
            assert g.record.angular_velocity is None  # type: ignore[union-attr]


def test_comments_header_and_closed_form_orientation(tmp_path: Path) -> None:
    (tmp_path / "imu.csv").write_text(
        "# exported by an Xsens tool\n"
        "t,roll_deg,pitch_deg,yaw_deg\n"
        "10.5,90,0,0\n"
        "# a comment between rows\n"
        "10.750000001,90,0,90\n"
    )
    (tmp_path / "encoder.csv").write_text("10.5,100\n10.75,600\n")
    with open_mission(tmp_path, load_config(overrides=["encoder.ticks_per_m=200"])) as mission:
        got = list(mission.messages())
    assert [m.t_ns for m in got] == [10_500_000_000, 10_500_000_000, 10_750_000_000, 10_750_000_001]
    imu = [m.record for m in got if m.role is Role.IMU]
    h = np.sqrt(0.5)
    np.testing.assert_allclose(imu[0].orientation_xyzw, [h, 0, 0, h], atol=1e-12)  # type: ignore[union-attr]
    # R = Rz(90°)·Rx(90°) maps y to z and x to y
    R = matrix_from_quaternion(imu[1].orientation_xyzw)  # type: ignore[union-attr]
    np.testing.assert_allclose(R @ [0, 1, 0], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(R @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    enc = [m.record.distance_m for m in got if m.role is Role.ENCODER]  # type: ignore[union-attr]
    assert enc == [0.0, 2.5]


def test_ring_sentinels_and_bad_rows(tmp_path: Path) -> None:
    (tmp_path / "ring.csv").write_text("t,r_0,r_1,r_2,r_3\n1.0,200,0,nan,-1\n2.0,-1,-1,-1,-1\n")
    with open_mission(tmp_path, load_config(overrides=["ring.invalid_value=-1"])) as mission:
        frames = [m.record for m in mission.messages()]
    np.testing.assert_array_equal(frames[0].radii_px, [200, np.nan, np.nan, np.nan])  # type: ignore[union-attr]
    np.testing.assert_allclose(frames[0].angles_rad, [0, np.pi / 2, np.pi, 3 * np.pi / 2])  # type: ignore[union-attr]
    assert np.isnan(frames[1].radii_px).all()  # type: ignore[union-attr]
    (tmp_path / "ring.csv").write_text("# comment\n1.0,200,201,202,203\n2.0,200,201,202\n")
    with pytest.raises(InputError, match=r"ring\.csv:3: 4 columns, expected 5"):
        open_mission(tmp_path)
    (tmp_path / "ring.csv").write_text("1.0,200,201\n1.5,200,abc\n")
    with open_mission(
        tmp_path
    ) as mission:  # opening only counts rows; values are checked when read
        with pytest.raises(InputError, match=r"ring\.csv:2: not a number"):
            list(mission.messages())
    (tmp_path / "ring.csv").write_text("1.0,200,201\nsoon,200,201\n")
    with pytest.raises(InputError, match=r"ring\.csv:2: time is not a number \('soon'\)"):
        open_mission(tmp_path)


def test_imu_without_orientation_cannot_be_logged(tmp_path: Path) -> None:
    with pytest.raises(
        InputError, match=r"imu\.csv: IMU sample at \d+ ns has no orientation to log"
    ):
        write_mission(
            tmp_path / "l", "logs", mission_messages(5, with_lidar=False), ticks_per_m=1.0
        )
    assert list(tmp_path.iterdir()) == []


def test_imu_rows_converted_in_blocks_equal_row_by_row(tmp_path: Path) -> None:
    """More rows than one conversion block: every sample as the row-by-row conversion gives it."""
    from pipeslam.geometry import matrix_from_rpy, quaternion_from_matrix
    from pipeslam.io.logs import _IMU_BLOCK, read_imu_csv

    rng = np.random.default_rng(21)
    n = 2 * _IMU_BLOCK + 17
    rpy = rng.uniform(-170.0, 170.0, size=(n, 3))
    rows = [
        f"{1.5 + 0.01 * k:.2f}," + ",".join(repr(float(v)) for v in r) for k, r in enumerate(rpy)
    ]
    path = tmp_path / "imu.csv"
    path.write_text("t,roll_deg,pitch_deg,yaw_deg\n" + "\n".join(rows) + "\n")
    got = list(read_imu_csv(path))
    assert [s.t_ns for s in got] == [1_500_000_000 + 10_000_000 * k for k in range(n)]
    for sample, r in zip(got, rpy, strict=True):
        expected = quaternion_from_matrix(matrix_from_rpy(np.radians(r)))
        np.testing.assert_allclose(sample.orientation_xyzw, expected, rtol=0, atol=1e-15)
