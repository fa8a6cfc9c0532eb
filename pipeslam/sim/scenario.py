"""Scenario files: the pipe, the robot's motion and the sensors with their imperfections.

A scenario is YAML validated by :class:`Scenario` (``extra="forbid"`` at every
level, so a misspelt key is an error naming it).  Built-in scenarios live in
``pipeslam.configs/scenarios``; ``load_scenario`` takes such a name or a path,
plus ``key.sub=value`` overrides (values parsed as YAML).  Nothing in the
simulator depends on a scenario's name or values.
"""

from __future__ import annotations

import importlib.resources
from collections.abc import Iterable
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from pipeslam.config import (
    Extrinsic,
    deep_merge,
    describe_validation_error,
    parse_override,
    read_yaml_mapping,
)
from pipeslam.errors import ConfigError
from pipeslam.sim.pipe_spec import PipeSpec

__all__ = [
    "EncoderSim",
    "ImuSim",
    "LidarSim",
    "RingSim",
    "RobotSpec",
    "Scenario",
    "SlipSpec",
    "StopSpec",
    "load_scenario",
    "scenario_names",
    "true_extrinsic",
]


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_assignment=True)


class StopSpec(_Spec):
    """The robot stops at pipe station ``station_m`` for ``duration_s``."""

    station_m: float
    duration_s: float = Field(gt=0.0)


class RobotSpec(_Spec):
    """How the robot moves (the base frame: x forward, y left, z up).

    Attributes
    ----------
    start_m : pipe station of the first pose.
    travel_m : distance driven along the axis; ``None`` drives to ``end_margin_m`` before the end.
    end_margin_m : where the robot stops before the end of the pipe when ``travel_m`` is ``None``.
    speed_mps : cruise speed; each leg between stops draws ±``speed_jitter`` around it.
    speed_jitter : relative spread of the cruise speed between legs.
    ramp_s : duration of a (raised-cosine) acceleration or braking.
    standstill_s : time standing still before starting and after arriving.
    stops : stops along the way.
    base_height_m : height of the base origin above the pipe wall it rides on (below the axis).
    lateral_offset_m : offset of the base to the left of the axis.
    roll_deg : mean roll about the pipe axis (the robot climbing the wall a little).
    roll_amplitude_deg, roll_period_m : roll oscillation about the mean along the pipe
        (a function of station, so the robot is still when standing).
    skew_yaw_deg, skew_pitch_deg : constant misalignment of the base to the axis.
    wobble_m, wobble_deg, wobble_hz : small vibration of position and attitude.
    """

    start_m: float = Field(default=0.3, ge=0.0)
    travel_m: float | None = Field(default=None, gt=0.0)
    end_margin_m: float = Field(default=0.5, ge=0.0)
    speed_mps: float = Field(default=0.1, gt=0.0)
    speed_jitter: float = Field(default=0.1, ge=0.0, lt=1.0)
    ramp_s: float = Field(default=1.0, gt=0.0)
    standstill_s: float = Field(default=1.0, ge=0.0)
    stops: list[StopSpec] = []
    base_height_m: float = Field(default=0.05, ge=0.0)
    lateral_offset_m: float = 0.0
    roll_deg: float = 0.0
    roll_amplitude_deg: float = 1.0
    roll_period_m: float = Field(default=2.0, gt=0.0)
    skew_yaw_deg: float = 0.0
    skew_pitch_deg: float = 0.0
    wobble_m: float = Field(default=0.0005, ge=0.0)
    wobble_deg: float = Field(default=0.1, ge=0.0)
    wobble_hz: float = Field(default=2.0, gt=0.0)


class LidarSim(_Spec):
    """A forward LiDAR modelled on the Livox MID-70 (rosette from two Risley prisms).

    Attributes
    ----------
    topic, msgtype : how it is recorded (``livox_ros_driver2/msg/CustomMsg`` or
        ``sensor_msgs/msg/PointCloud2``).
    extrinsic : its nominal pose in the base frame (``T_base_lidar``; x = boresight),
        what mission.yaml gets.
    extrinsic_error : the true mounting is ``T_nominal · T_error`` (a calibration error; 0 by default).
    points_per_second, frame_rate_hz : point rate and frame rate (stamp = frame start).
    fov_deg : full circular field of view.
    prism_hz : the two prisms' rotation rates (opposite signs, incommensurate).
    blind_m : no return closer than this.
    max_range_m : no return farther than this.
    range_noise_m : range noise σ far away; σ(r) = σ_far + short_noise_m·exp(−r/short_scale_m).
    short_noise_m, short_scale_m : the extra noise at short range.
    mixed_pixel_jump : relative range jump between consecutive points that makes a
        mixed-pixel return (range between the two, tagged 2).
    outlier_tagged : fraction of points replaced by multipath/dust returns at a random
        fraction of the true range, tagged 1..3.
    outlier_untagged : fraction of such outliers left tagged 0.
    false_tag : fraction of good points tagged as noise anyway.
    """

    topic: str = "/livox/lidar"
    msgtype: str = "livox_ros_driver2/msg/CustomMsg"
    extrinsic: Extrinsic = Extrinsic()
    extrinsic_error: Extrinsic = Extrinsic()
    points_per_second: float = Field(default=100_000.0, gt=0.0)
    frame_rate_hz: float = Field(default=10.0, gt=0.0)
    fov_deg: float = Field(default=70.4, gt=0.0, lt=180.0)
    prism_hz: tuple[float, float] = (159.85, -286.11)
    blind_m: float = Field(default=0.05, ge=0.0)
    max_range_m: float = Field(default=30.0, gt=0.0)
    range_noise_m: float = Field(default=0.002, ge=0.0)
    short_noise_m: float = Field(default=0.008, ge=0.0)
    short_scale_m: float = Field(default=0.3, gt=0.0)
    mixed_pixel_jump: float = Field(default=0.15, gt=0.0)
    outlier_tagged: float = Field(default=0.01, ge=0.0, lt=1.0)
    outlier_untagged: float = Field(default=0.0005, ge=0.0, lt=1.0)
    false_tag: float = Field(default=0.002, ge=0.0, lt=1.0)


class RingSim(_Spec):
    """A structured-light ring rig: a laser cone and a camera on its axis.

    Attributes
    ----------
    topic : the ``sensor_msgs/LaserScan`` topic of image radii.
    extrinsic : nominal ``T_base_ring`` (x along the rig's axis); extrinsic_error as for the LiDAR.
    rate_hz, jitter_ms : frame rate and the σ of the capture-time jitter.
    focal_px : pinhole focal length f_c in pixels.
    cone_half_angle_deg : laser cone half-angle α.
    baseline_m : t_z, the cone apex's distance behind the camera.
    center_px : image-centre offset added to the image coordinates.
    n_angles : image angles per frame (equally spaced from 0).
    noise_px : σ of the sub-pixel noise on r_c.
    shadow_sectors_deg : image-angle sectors hidden by cables (always the sentinel).
    no_laser_prob : probability that a whole frame shows no laser.
    reflection_prob : probability that a frame shows a reflection (a stretch of the ring
        seen farther away than the wall); ×``reflection_obstacle_gain`` with an obstacle
        within ``reflection_range_m`` ahead.
    reflection_width_deg, reflection_scale : the stretch's width range and the range of its
        distance factor beyond the wall.
    invalid_value : the sentinel written where no laser is seen.
    focal_error_px, cone_half_angle_error_deg, baseline_error_m : the true rig differs from the
        nominal calibration (what mission.yaml gets) by these (0 by default).
    """

    topic: str = "/ring/scan"
    extrinsic: Extrinsic = Extrinsic()
    extrinsic_error: Extrinsic = Extrinsic()
    rate_hz: float = Field(default=15.0, gt=0.0)
    jitter_ms: float = Field(default=1.0, ge=0.0)
    focal_px: float = Field(default=600.0, gt=0.0)
    cone_half_angle_deg: float = Field(default=60.0, gt=0.0, lt=90.0)
    baseline_m: float = Field(default=0.05, gt=0.0)
    center_px: tuple[float, float] = (0.0, 0.0)
    n_angles: int = Field(default=360, ge=8)
    noise_px: float = Field(default=0.15, ge=0.0)
    shadow_sectors_deg: list[tuple[float, float]] = []
    no_laser_prob: float = Field(default=0.01, ge=0.0, le=1.0)
    reflection_prob: float = Field(default=0.02, ge=0.0, le=1.0)
    reflection_obstacle_gain: float = Field(default=10.0, ge=1.0)
    reflection_range_m: float = Field(default=0.5, gt=0.0)
    reflection_width_deg: tuple[float, float] = (10.0, 40.0)
    reflection_scale: tuple[float, float] = (1.3, 2.5)
    invalid_value: float = 100.0
    focal_error_px: float = 0.0
    cone_half_angle_error_deg: float = 0.0
    baseline_error_m: float = 0.0


class ImuSim(_Spec):
    """An IMU with an orientation filter (Xsens-style).

    Attributes
    ----------
    topic, extrinsic : topic and nominal ``T_base_imu``; extrinsic_error as for the LiDAR.
    rate_hz : sample rate (100–400 Hz).
    gyro_noise, gyro_bias : white-noise density (rad/s/√Hz) and σ of the constant bias (rad/s).
    accel_noise, accel_bias : the same for the accelerometer (m/s²/√Hz, m/s²).
    orientation : whether messages carry an orientation.
    drift_rp_deg_per_min, drift_yaw_deg_per_min : orientation drift rates (a random walk
        scaled so its RMS after one minute is this, plus a linear trend of the same size).
    orientation_noise_deg : white noise on the reported orientation.
    yaw_reference_deg : yaw of the IMU's world frame relative to the map; ``None`` draws it.
    """

    topic: str = "/imu/data"
    extrinsic: Extrinsic = Extrinsic()
    extrinsic_error: Extrinsic = Extrinsic()
    rate_hz: float = Field(default=200.0, ge=1.0)
    gyro_noise: float = Field(default=0.003, ge=0.0)
    gyro_bias: float = Field(default=0.002, ge=0.0)
    accel_noise: float = Field(default=0.02, ge=0.0)
    accel_bias: float = Field(default=0.03, ge=0.0)
    orientation: bool = True
    drift_rp_deg_per_min: float = Field(default=0.067, ge=0.0)
    drift_yaw_deg_per_min: float = Field(default=0.33, ge=0.0)
    orientation_noise_deg: float = Field(default=0.02, ge=0.0)
    yaw_reference_deg: float | None = None


class SlipSpec(_Spec):
    """A wheel slip: from pipe station ``station_m`` the encoder counts ``slip_m`` extra over ``duration_s``."""

    station_m: float
    slip_m: float = Field(gt=0.0)
    duration_s: float = Field(default=1.0, gt=0.0)


class EncoderSim(_Spec):
    """A wheel encoder.

    Attributes
    ----------
    topic, msgtype : ``nav_msgs/msg/Odometry`` or ``sensor_msgs/msg/JointState``.
    rate_hz : message rate.
    ticks_per_m : encoder resolution (distance is quantised to whole ticks).
    wheel_radius_m : wheel radius (JointState angle = distance / radius).
    scale_error : true relative error of the nominal ``ticks_per_m`` (counts = (1+e)·distance).
    slips : wheel slips.
    """

    topic: str = "/wheel/odom"
    msgtype: str = "nav_msgs/msg/Odometry"
    rate_hz: float = Field(default=50.0, gt=0.0)
    ticks_per_m: float = Field(default=12026.25, gt=0.0)
    wheel_radius_m: float = Field(default=0.03, gt=0.0)
    scale_error: float = Field(default=0.005, gt=-0.5, lt=0.5)
    slips: list[SlipSpec] = []


class Scenario(_Spec):
    """A simulated mission.

    Attributes
    ----------
    name : a label written to truth.json (nothing depends on it).
    description : free text.
    sensor : ``lidar`` (forward LiDAR) or ``ring`` (laser-ring rig); IMU and encoder always.
    length_m : total pipe length; when set, the last straight piece is resized to reach it
        and anomalies, joints, stops and slips beyond the new end are dropped.
    start_time_s : the first stamp (UNIX seconds).
    pipe, robot, lidar, ring, imu, encoder : see their models.
    """

    name: str = "custom"
    description: str = ""
    sensor: Literal["lidar", "ring"] = "lidar"
    length_m: float | None = Field(default=None, gt=0.0)
    start_time_s: float = Field(default=1_700_000_000.0, ge=0.0)
    pipe: PipeSpec
    robot: RobotSpec = RobotSpec()
    lidar: LidarSim = LidarSim()
    ring: RingSim = RingSim()
    imu: ImuSim = ImuSim()
    encoder: EncoderSim = EncoderSim()


def true_extrinsic(sensor: LidarSim | RingSim | ImuSim) -> np.ndarray:
    """The sensor's true ``T_base_sensor`` (4, 4): nominal extrinsic times its error."""
    return sensor.extrinsic.T_base_sensor @ sensor.extrinsic_error.T_base_sensor


def _scenario_dir() -> Path:
    return Path(str(importlib.resources.files("pipeslam.configs") / "scenarios"))


def scenario_names() -> list[str]:
    """Names of the built-in scenarios (files in ``pipeslam.configs/scenarios``)."""
    return sorted(p.stem for p in _scenario_dir().glob("*.yaml"))


def load_scenario(name_or_path: str | Path, overrides: Iterable[str] = ()) -> Scenario:
    """Read a scenario by built-in name or YAML path, then apply ``key.sub=value`` overrides.

    Raises :class:`ConfigError` naming the file and the dotted key at fault.
    """
    path = Path(name_or_path)
    if not path.suffix and not path.exists():
        path = _scenario_dir() / f"{name_or_path}.yaml"
        if not path.exists():
            raise ConfigError(
                f"scenario {str(name_or_path)!r}: not a file and not one of {', '.join(scenario_names())}"
            )
    data: dict[str, Any] = read_yaml_mapping(path, "scenario")
    override_list = list(overrides)
    for text in override_list:
        data = deep_merge(data, parse_override(text))
    source = f"{path} with --set" if override_list else str(path)
    try:
        return Scenario.model_validate(data)
    except ValidationError as err:
        raise ConfigError(describe_validation_error(err, source)) from err
