"""The configuration: defaults mirrored in configs/default.yaml, typos and contradictions rejected."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from pipeslam.config import PipeslamConfig, config_to_yaml, load_config, parse_override
from pipeslam.errors import ConfigError

REPO = Path(__file__).resolve().parents[1]


def test_default_yaml_mirrors_the_code_defaults() -> None:
    on_disk = yaml.safe_load((REPO / "configs" / "default.yaml").read_text())
    assert on_disk == yaml.safe_load(config_to_yaml(PipeslamConfig()))


def test_default_yaml_loads_as_a_config_file() -> None:
    assert load_config([REPO / "configs" / "default.yaml"]) == PipeslamConfig()


def test_precedence_base_then_files_then_overrides(tmp_path: Path) -> None:
    f = tmp_path / "c.yaml"
    f.write_text("lidar: {min_range_m: 0.5, max_range_m: 6.0}\n")
    cfg = load_config([f], ["lidar.max_range_m=7"], base={"lidar": {"min_range_m": 0.2, "topic": "/scan"}})
    assert cfg.lidar.min_range_m == 0.5  # file beats base
    assert cfg.lidar.max_range_m == 7.0  # override beats file
    assert cfg.lidar.topic == "/scan"  # base kept where nothing overrides it


def test_typo_in_a_nested_section_names_the_dotted_key(tmp_path: Path) -> None:
    f = tmp_path / "typo.yaml"
    f.write_text("lidar:\n  extrinsic: {xyz: [0, 0, 0], rpy_dg: [0, 0, 0]}\n")
    with pytest.raises(ConfigError, match=r"typo\.yaml: lidar\.extrinsic\.rpy_dg: unknown key"):
        load_config([f])


def test_typo_in_an_override_is_reported_as_an_override() -> None:
    with pytest.raises(ConfigError, match=r"with --set: encoder\.tiks_per_m: unknown key"):
        load_config([], ["encoder.tiks_per_m=100"])


def test_cross_field_check_raises_instead_of_fixing() -> None:
    with pytest.raises(ConfigError, match=r"min_range_m \(9\.0\) must be below max_range_m \(8\.0\)"):
        load_config([], ["lidar.min_range_m=9"])


def test_bad_type_and_bad_override_syntax() -> None:
    with pytest.raises(ConfigError, match=r"ring\.focal_px"):
        load_config([], ["ring.focal_px=abc"])
    with pytest.raises(ConfigError, match=r"expected section\.key=value"):
        parse_override("lidar.min_range_m")


def test_missing_and_malformed_files(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"nope\.yaml: cannot read config"):
        load_config([tmp_path / "nope.yaml"])
    bad = tmp_path / "list.yaml"
    bad.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match=r"list\.yaml: a config must be a mapping"):
        load_config([bad])


def test_extrinsic_follows_urdf_rpy_convention() -> None:
    cfg = load_config([], ["imu.extrinsic.xyz=[0.1, 0.2, 0.3]", "imu.extrinsic.rpy_deg=[0, 0, 90]"])
    T = cfg.imu.extrinsic.T_base_sensor
    np.testing.assert_allclose(T[:3, 3], [0.1, 0.2, 0.3])
    np.testing.assert_allclose(T[:3, :3] @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-12)
