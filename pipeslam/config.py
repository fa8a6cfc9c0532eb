"""Mission and pipeline configuration.

Every section is a pydantic model with ``extra="forbid"``, so a typo anywhere
(``lidar.min_rnage_m``) is an error naming the key, never silently ignored.
Defaults live here and are mirrored in ``configs/default.yaml`` (a test keeps
the two equal).  A configuration is resolved from, in increasing precedence:
the defaults, a mission's own ``mission.yaml``, ``--config FILE`` files, and
``--set section.key=value`` overrides.  Cross-field checks raise; nothing is
silently fixed.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from pipeslam.errors import ConfigError
from pipeslam.geometry import transform_from_xyz_rpy_deg

__all__ = [
    "AnalysisConfig",
    "CameraConfig",
    "EncoderConfig",
    "EstimatorConfig",
    "Extrinsic",
    "FrontendConfig",
    "ImuConfig",
    "LidarConfig",
    "LidarFrontendConfig",
    "PipeConfig",
    "PipeslamConfig",
    "ReaderConfig",
    "ReportConfig",
    "RingConfig",
    "RingFrontendConfig",
    "config_to_yaml",
    "deep_merge",
    "describe_validation_error",
    "load_config",
    "parse_override",
    "read_yaml_mapping",
]


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_assignment=True)


class Extrinsic(_Section):
    """A sensor's pose in the base frame: ``xyz`` metres, URDF ``rpy_deg``."""

    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def T_base_sensor(self) -> np.ndarray:
        return transform_from_xyz_rpy_deg(self.xyz, self.rpy_deg)


class ReaderConfig(_Section):
    """How mission files are read."""

    on_time_backwards: Literal["skip", "stop"] = Field(
        "skip",
        description="a stamp older than its stream's previous one: skip the message "
        "(warn and keep going) or stop with an error",
    )


class LidarConfig(_Section):
    topic: str | None = None
    extrinsic: Extrinsic = Extrinsic()
    min_range_m: float = Field(1.0, ge=0.0)
    max_range_m: float = Field(8.0, gt=0.0)
    keep_tags: tuple[int, ...] = Field(
        (0,), description="Livox spatial-confidence values (tag bits 1..0) to keep"
    )

    @model_validator(mode="after")
    def _ranges(self) -> LidarConfig:
        if self.min_range_m >= self.max_range_m:
            raise ValueError(
                f"min_range_m ({self.min_range_m}) must be below max_range_m ({self.max_range_m})"
            )
        if any(t not in (0, 1, 2, 3) for t in self.keep_tags):
            raise ValueError(f"keep_tags must be values of 0..3, got {list(self.keep_tags)}")
        return self


class ImuConfig(_Section):
    topic: str | None = None
    extrinsic: Extrinsic = Extrinsic()


class EncoderConfig(_Section):
    topic: str | None = None
    wheel_radius_m: float | None = Field(None, gt=0.0)
    ticks_per_m: float = Field(12026.25, gt=0.0)


class RingConfig(_Section):
    topic: str | None = None
    focal_px: float | None = Field(None, gt=0.0)
    cone_half_angle_deg: float | None = Field(None, gt=0.0, lt=90.0)
    baseline_m: float | None = Field(None, gt=0.0)
    center_px: tuple[float, float] = (0.0, 0.0)
    invalid_value: float = 100.0
    extrinsic: Extrinsic = Extrinsic()


class CameraConfig(_Section):
    topic: str | None = None


class PipeConfig(_Section):
    nominal_diameter_m: float | None = Field(
        None, gt=0.0, description="a weak prior only; estimates are not pulled to it"
    )


class LidarFrontendConfig(_Section):
    """LiDAR front end: preprocessing, deskew, keyframes, wall labelling, registration."""

    sor_enabled: bool = Field(True, description="statistical outlier removal on each scan")
    sor_neighbors: int = Field(16, ge=2, description="neighbours for the outlier statistic")
    sor_std_ratio: float = Field(3.0, gt=0.0, description="drop points beyond mean + k*std")
    sor_voxel_m: float = Field(0.0, ge=0.0, description="LiDAR front end: outlier statistic among voxels of this size (0 = the keyframe voxels)")
    sor_cell_m: float = Field(
        0.02, gt=0.0, description="LiDAR front end: only single-return voxels alone in a cube of this edge are judged outliers"
    )
    voxel_m: float = Field(0.01, ge=0.0, description="keyframe voxel size (0 = no downsampling)")
    scan_max_points: int = Field(
        0, ge=0, description="LiDAR front end: a scan's points beyond tags and range gate thinned at random to about this many before deskew (0 = all)"
    )
    deskew: bool = Field(True, description="motion-compensate points with per-point times")
    deskew_knots: int = Field(16, ge=2, description="predicted poses sampled across a frame")
    keyframe_distance_m: float = Field(0.10, gt=0.0, description="close a keyframe after this travel")
    keyframe_rotation_deg: float = Field(5.0, gt=0.0, description="... or this rotation")
    keyframe_time_s: float = Field(1.0, gt=0.0, description="... or this time span")
    range_sigma_m: float = Field(0.02, gt=0.0, description="1-sigma range noise of the sensor")
    beam_divergence_deg: float = Field(0.28, ge=0.0, description="full beam divergence")
    wall_band_sigma: float = Field(3.0, gt=0.0, description="wall inlier band in residual sigmas")
    wall_band_min_m: float = Field(0.01, ge=0.0, description="narrowest wall inlier half-band")
    fit_min_points: int = Field(200, ge=10, description="fewest wall points for a local fit")
    fit_max_points: int = Field(5000, ge=10, description="the local cylinder is fitted to at most this many points")
    bend_angle_deg: float = Field(2.0, gt=0.0, description="front/back axis angle that marks a bend")
    sector_outside_deg: float = Field(45.0, gt=0.0, description="sector beyond R that marks a junction")
    end_fraction: float = Field(0.05, gt=0.0, lt=1.0, description="share of points beyond the wall end that marks an end")
    max_correspondence_m: float = Field(0.05, gt=0.0, description="ICP correspondence distance")
    robust_kernel_m: float = Field(0.02, gt=0.0, description="Tukey kernel width of the ICP")
    max_iterations: int = Field(30, ge=1)
    icp_tolerance_chi2: float = Field(
        0.1, ge=0.0, description="ICP stops when a step lowers the cost by less than this (chi-square units)"
    )
    normal_radius_m: float = Field(0.05, gt=0.0, description="radius for target normals")
    information_patch_m: float = Field(
        0.1, gt=0.0, description="ICP residuals within one cube of this edge count as one correlated patch"
    )
    feature_bias_rel: float = Field(
        1.0, ge=0.0, description="ICP information: 1-sigma shared offset of off-wall residuals, in their robust scale"
    )
    source_voxel_m: float = Field(
        0.03, ge=0.0, description="fitted-wall points registered: thinned to this voxel (0 = all)"
    )
    icp_prior_sigma_m: float = Field(
        0.01, gt=0.0, description="ICP solve: 1-sigma pull to the predicted translation (not in the information)"
    )
    icp_prior_sigma_deg: float = Field(
        0.5, gt=0.0, description="ICP solve: 1-sigma pull to the predicted rotation (not in the information)"
    )
    local_map_keyframes: int = Field(5, ge=1, description="keyframes kept in the local map")
    local_map_voxel_m: float = Field(0.01, gt=0.0)


class RingFrontendConfig(_Section):
    """Laser-ring front end: triangulation noise, frame skipping, reflections, per-frame fit."""

    sigma_rc_px: float = Field(0.3, gt=0.0, description="1-sigma sub-pixel noise of the image radius r_c")
    min_valid_points: int = Field(20, ge=6, description="skip frames with fewer triangulated points")
    deviation_sigma: float = Field(4.0, gt=0.0, description="wall band in robust residual sigmas")
    deviation_min_m: float = Field(0.001, gt=0.0, description="narrowest wall half-band (m)")
    history_frames: int = Field(5, ge=0, description="previous fits a reflection must also stand out from")
    tilt_prior_sigma_deg: float = Field(
        5.0, gt=0.0, description="prior 1-sigma of the pipe axis tilt about the base x axis"
    )
    fit_ovality: bool = Field(
        False, description="fit the cos/sin 2phi ovality of each ring (leaves the tilt to its prior)"
    )
    fit_max_iterations: int = Field(30, ge=1)
    keyframe_fit_max_points: int = Field(
        1500, ge=30, description="wall points (an even subsample) a ring keyframe's cylinder fit uses; the map keeps all"
    )


class FrontendConfig(_Section):
    """LiDAR and ring front-end settings (filled in by the front-end modules)."""

    lidar: LidarFrontendConfig = LidarFrontendConfig()
    ring: RingFrontendConfig = RingFrontendConfig()


class EstimatorConfig(_Section):
    """Factor-graph settings: keyframes, noise models of each factor, the online window.

    Odometry noise per keyframe step of length Δd, beyond the encoder's scale
    error (one variable with prior σ ``encoder_scale_sigma_rel``): along-track
    σ = ``encoder_sigma_rel``·Δd + ``encoder_sigma_floor_m``; lateral and
    vertical (non-holonomic) σ = ``nonholonomic_sigma_rel``·Δd + floor;
    rotation σ = ``gyro_sigma_rad_per_m``·Δd + ``gyro_sigma_floor_rad``.
    """

    keyframe_distance_m: float = Field(0.03, gt=0.0, description="ring keyframe spacing")
    keyframe_max_interval_s: float = Field(2.0, gt=0.0)
    online_lag_m: float = Field(1.5, gt=0.0, description="window of --mode online, metres of travel")
    encoder_scale_sigma_rel: float = Field(
        0.02, gt=0.0, description="prior on the encoder's scale error (a variable of the graph)"
    )
    encoder_direction_sigma_deg: float = Field(
        3.0, gt=0.0, description="prior on the wheels' travel direction in the base frame (yaw, pitch)"
    )
    encoder_sigma_rel: float = Field(0.003, gt=0.0, description="random step error beyond the scale")
    encoder_sigma_floor_m: float = Field(0.0003, gt=0.0)
    nonholonomic_sigma_rel: float = Field(
        0.1,
        gt=0.0,
        description=(
            "encoder's lateral and vertical σ per metre of step; looser than a crawler's real wobble (about 1 %)"
            " because each step's across-travel cost, joint-optimised, pulls the unobserved scale down"
            " (0.02 shrank a 100 m ring mission's scale by 1.1 %)"
        ),
    )
    gyro_sigma_rad_per_m: float = Field(0.003, gt=0.0)
    gyro_sigma_floor_rad: float = Field(2e-4, gt=0.0)
    attitude_sigma_deg: float = Field(0.15, gt=0.0)
    attitude_correlation_m: float = Field(
        0.5, gt=0.0, description="travel over which the IMU's attitude errors stay correlated (σ inflated to match)"
    )
    attitude_drift_deg_per_min: float = Field(
        0.1, ge=0.0, description="drift of the IMU orientation's roll and pitch (an AHRS's), correlated over a minute"
    )
    heading_drift_deg_per_min: float = Field(
        0.3,
        ge=0.0,
        description=(
            "drift of the IMU orientation's heading (an AHRS's yaw, which nothing in a pipe references),"
            " correlated over a minute: widens each gyro factor about the vertical"
        ),
    )
    accel_gravity: bool = Field(
        True, description="each keyframe's mean specific force as a gravity factor with the accelerometer's bias (G(0))"
    )
    accel_bias_sigma_m_s2: float = Field(0.05, gt=0.0, description="prior on each axis of the accelerometer's bias")
    accel_sigma_floor_deg: float = Field(0.01, gt=0.0, description="smallest tilt sigma of one keyframe's accelerometer mean")
    first_pose_sigma_yaw_deg: float = Field(
        0.1, gt=0.0, description="heading of the first keyframe against the map frame (set at the first encoder sample)"
    )
    encoder_kernel: Literal["none", "huber", "cauchy"] = "cauchy"
    icp_information_scale: float = Field(
        0.5, gt=0.0, le=1.0, description="share of the front end's ICP information trusted"
    )
    icp_check_keyframes: int = Field(
        15, ge=3, description="keyframes over which ICP's axial agreement with the encoder sets its weight"
    )
    icp_cylinder_blind_only: bool = Field(
        True, description="where the axis is fitted, keep only the ICP's axial and roll information (no double count)"
    )
    axis_window_m: tuple[float, float] = Field(
        (0.0, 1.5), description="LiDAR: axial range ahead of the base whose wall points fit the local axis"
    )
    axis_sigma_scale: float = Field(3.0, ge=1.0, description="inflation of the local fit's covariance")
    axis_sigma_floor_m: float = Field(
        2e-4, gt=0.0, description="smallest axis-offset sigma of one keyframe's fit (the radius: radius_sigma_*)"
    )
    axis_sigma_floor_deg: float = Field(0.05, gt=0.0, description="smallest axis-direction sigma of one fit")
    radius_sigma_scale: float = Field(
        1.0, gt=0.0, description="inflation of one fit's own radius sigma (its points' scatter, independent per keyframe)"
    )
    radius_sigma_correlated_m: float = Field(
        2e-6, ge=0.0, description="radius error all fits of one stretch of wall share (its shape, the viewing geometry)"
    )
    radius_sigma_systematic_m: float = Field(
        5e-6, ge=0.0, description="radius error a whole mission shares (front-end biases left after their "
        "corrections, docs/consistency.md): added to every piece's sigma and never averaged across pieces"
    )
    keyframe_jitter_m: float = Field(
        3e-4, ge=0.0, description="ring: lateral misregistration of the frames inside one keyframe (vibration)"
    )
    axis_max_sigma_deg: float = Field(
        3.0, gt=0.0, description="no axis factor from a fit whose direction is this uncertain (one ring, standing still)"
    )
    axis_max_misfit: float = Field(
        2.5, gt=0.0, description="no axis factor where the fit's σ0 exceeds this many point sigmas (bends)"
    )
    bend_torus: bool = Field(
        True, description="ring: keyframes whose wall misfits a cylinder are fitted by a torus tied to a bend landmark"
    )
    bend_max_points: int = Field(300, ge=10, description="ring: wall points of one keyframe in its torus factor")
    bend_max_misfit: float = Field(
        1.5, gt=0.0, description="ring: no torus factor where the torus fit's σ0 exceeds this many point sigmas"
    )
    bend_sigma_scale: float = Field(
        3.0, ge=1.0, description="ring: inflation of the torus factor's point sigmas (max of the point's and the fit's)"
    )
    piece_max_angle_deg: float = Field(0.5, gt=0.0, description="a new pipe piece when the axis turns more")
    piece_max_length_m: float = Field(5.0, gt=0.0)
    joint_max_deflection_deg: float = Field(
        10.0, gt=0.0, description="consecutive pieces turning more (or with unfitted keyframes between) meet in a bend"
    )
    joint_sigma_deflection_deg: float = Field(5.0, gt=0.0, description="between consecutive pieces")
    joint_sigma_offset_m: float = Field(0.005, gt=0.0)
    map_voxel_m: float = Field(0.005, gt=0.0, description="voxel of the fused map")
    pipe_end: bool = Field(
        True, description="LiDAR: where the wall ends (an open end's rim), a landmark along the axis, from the raw wall points"
    )
    pipe_end_band_rel: float = Field(
        0.2, gt=0.0, description="raw points within this share of the radius of the fitted wall measure the rim"
    )
    pipe_end_tail_points: int = Field(8, ge=2, description="a clock sector's last wall points whose spacing sets its gap")
    pipe_end_sectors: int = Field(12, ge=4, description="clock sectors about the axis whose rims are compared")
    pipe_end_min_sectors: int = Field(8, ge=3, description="sectors that must see the rim")
    pipe_end_min_points: int = Field(20, ge=3, description="wall points a sector needs")
    pipe_end_sigma_floor_m: float = Field(1.5e-3, gt=0.0, description="smallest axial sigma of one keyframe's rim")
    pipe_end_sigma_cross_m: float = Field(0.05, gt=0.0, description="loose sigma of the rim point across the axis")
    pipe_end_gate_m: float = Field(0.1, gt=0.0, description="a rim this far from the last one's landmark is a new end")
    axial_links: bool = Field(
        True, description="LiDAR: link keyframes whose wall signatures (joints, edges) match along the axis, 0.5-1.35 m apart"
    )
    axial_bin_m: float = Field(0.0025, gt=0.0, description="bin of the axial wall signature")
    axial_threshold: float = Field(1.5, ge=0.0, description="soft threshold of a bin's density contrast, sigma")
    axial_search_m: float = Field(0.25, gt=0.0, description="shifts searched either side of the predicted one")
    axial_min_score: float = Field(25.0, gt=0.0, description="smallest signature correlation that makes a link")
    axial_max_ratio: float = Field(
        0.45, gt=0.0, lt=1.0, description="a link needs every shift 4 bins away to score below this share of the peak"
    )
    axial_sigma_scale: float = Field(
        4.0, gt=0.0, description="link sigma per sigma from the peak's curvature (calibrated on sewer-32 truth)"
    )
    axial_sigma_floor_m: float = Field(3e-4, gt=0.0, description="smallest sigma of one link")
    axial_min_baseline_m: float = Field(0.5, gt=0.0, description="shortest travel between linked keyframes (> axial_search_m)")
    axial_max_baseline_m: float = Field(1.35, gt=0.0, description="longest (kept within 0.9 online_lag_m)")
    axial_min_overlap_m: float = Field(0.3, gt=0.0, description="wall both signatures judged, along the axis")
    axial_max_links: int = Field(3, ge=1, description="links per keyframe, spread over the matched baselines")
    axial_kernel_width: float = Field(3.0, gt=0.0, description="Cauchy width of a link, sigmas")
    slip_hypotheses: bool = Field(
        True, description="batch: re-solve with the poses after a group of agreeing outlier links moved back "
        "(a wheel slip the solve kept) and keep the lower robust cost"
    )


class AnalysisConfig(_Section):
    """Profile, deviation and anomaly settings."""

    profile_step_m: float = Field(0.10, gt=0.0)
    station_step_m: float = Field(0.05, gt=0.0, description="centreline station spacing")
    centerline_slice_m: float | None = Field(
        None, gt=0.0, description="slice length of the axis fits (default: half the pipe radius, 2 … 10 cm)"
    )
    centerline_smooth_slices: int = Field(5, ge=3, description="Savitzky-Golay window (odd, slices)")
    centerline_iterations: int = Field(4, ge=1)
    wall_harmonics: int = Field(2, ge=1, le=6, description="Fourier order K of the clean section")
    min_points_per_slice: int = Field(30, ge=6)
    grid_step_m: float = Field(0.02, gt=0.0, description="unrolled wall cell length")
    grid_clock_deg: float = Field(5.0, gt=0.0, le=90.0, description="unrolled wall cell width")
    reference_iterations: int = Field(2, ge=1, description="refits of the clean wall with anomalies masked")
    reference_slices: int = Field(7, ge=1, description="running-median window of the clean wall (profile slices)")
    detect_depth_m: float = Field(0.003, gt=0.0, description="smallest anomaly depth reported")
    noise_factor: float = Field(5.0, gt=0.0, description="detection threshold in units of the grid noise")
    region_factor: float = Field(2.5, gt=0.0, description="region-growing threshold in grid noise units")
    min_component_cells: int = Field(3, ge=1)
    obstacle_min_slope: float = Field(
        1.0, gt=0.0, description="steepest wall slope (m/m; 1 = 45 deg) from which inward is an obstacle, not a dent"
    )
    dent_max_width_deg: float = Field(
        120.0, gt=0.0, le=360.0, description="a smooth inward bulge wider than this is ovality, not a dent"
    )
    deposit_min_length_m: float = Field(0.3, gt=0.0, description="shorter inward material at the invert is an obstacle")
    deposit_clock_tolerance_deg: float = Field(60.0, ge=0.0, le=180.0)
    joint_max_length_m: float = Field(0.04, gt=0.0, description="widest band along the axis that is a joint gap")
    joint_bin_m: float = Field(0.01, gt=0.0, description="ring length of the joint-gap search")
    joint_min_fraction: float = Field(
        0.25, gt=0.0, le=1.0, description="share of a ring's points stepping outward at a joint"
    )
    joint_min_width_deg: float = Field(
        210.0, gt=0.0, le=360.0, description="a joint gap runs all round: clock it must show on at least"
    )
    joint_min_excess: float = Field(
        0.04,
        gt=0.0,
        le=1.0,
        description="outward share above the wall's rate at each view distance, the strongest view left out, at a joint",
    )
    joint_view_cell_m: float = Field(
        0.05, gt=0.0, description="poses closer than this along the pipe count as one view (a standstill is one view)"
    )
    junction_min_width_deg: float = Field(20.0, gt=0.0)
    junction_min_length_m: float = Field(0.05, gt=0.0)
    junction_min_depth_m: float = Field(0.02, gt=0.0)
    bend_min_angle_deg: float = Field(5.0, gt=0.0)
    segment_max_length_m: float = Field(3.0, gt=0.0, description="longest straight part fitted as one cylinder")
    bend_min_curvature_per_m: float = Field(0.05, gt=0.0, description="curvature above which the axis bends")
    bend_window_m: float | None = Field(
        None, gt=0.0, description="half-baseline of the curvature estimate (default: twice the pipe radius, 5 … 25 cm)"
    )
    end_min_travel_m: float = Field(
        0.2, gt=0.0, description="an open end: the far limit of view stays put while the robot travels this far"
    )


class ReportConfig(_Section):
    colormap: str = Field("cividis", description="matplotlib colour map of map.ply, or 'thesis'")
    deviation_range_m: float = Field(0.02, gt=0.0, description="deviation at the ends of the colour scale")
    extra_cloud_formats: tuple[Literal["pcd", "las"], ...] = ()
    max_plot_points: int = Field(30000, ge=100, description="points drawn in the plan and side views")
    max_sections: int = Field(12, ge=0, description="anomaly cross-sections drawn")


class PipeslamConfig(_Section):
    """The whole configuration of a run."""

    reader: ReaderConfig = ReaderConfig()
    lidar: LidarConfig = LidarConfig()
    imu: ImuConfig = ImuConfig()
    encoder: EncoderConfig = EncoderConfig()
    ring: RingConfig = RingConfig()
    camera: CameraConfig = CameraConfig()
    pipe: PipeConfig = PipeConfig()
    frontend: FrontendConfig = FrontendConfig()
    estimator: EstimatorConfig = EstimatorConfig()
    analysis: AnalysisConfig = AnalysisConfig()
    report: ReportConfig = ReportConfig()


def deep_merge(base: dict[str, Any], update: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in update.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = deep_merge(dict(out[key]), value)
        else:
            out[key] = value
    return out


def parse_override(text: str) -> dict[str, Any]:
    """``"lidar.min_range_m=0.5"`` → ``{"lidar": {"min_range_m": 0.5}}`` (value parsed as YAML)."""
    key, sep, raw = text.partition("=")
    if not sep or not key.strip():
        raise ConfigError(f"--set {text!r}: expected section.key=value")
    try:
        value = yaml.safe_load(raw) if raw.strip() else None
    except yaml.YAMLError as err:
        raise ConfigError(f"--set {text!r}: value is not valid YAML ({err})") from err
    nested: dict[str, Any] = {}
    node = nested
    parts = [p.strip() for p in key.split(".")]
    for part in parts[:-1]:
        node = node.setdefault(part, {})
    node[parts[-1]] = value
    return nested


def read_yaml_mapping(path: Path, what: str = "config") -> dict[str, Any]:
    """The mapping a YAML file holds; ``ConfigError`` naming the file if it is unreadable or not a mapping."""
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except OSError as err:
        raise ConfigError(f"{path}: cannot read {what} ({err.strerror or err})") from err
    except yaml.YAMLError as err:
        raise ConfigError(f"{path}: not valid YAML ({err})") from err
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: a {what} must be a mapping of sections, got {type(data).__name__}")
    return data


def describe_validation_error(err: ValidationError, source: str) -> str:
    first = err.errors()[0]
    where = ".".join(str(p) for p in first["loc"]) or "(top level)"
    msg = first["msg"]
    if first["type"] == "extra_forbidden":
        msg = "unknown key"
    more = f" (and {err.error_count() - 1} more)" if err.error_count() > 1 else ""
    return f"{source}: {where}: {msg}{more}"


def load_config(
    files: Iterable[Path] = (),
    overrides: Iterable[str] = (),
    base: Mapping[str, Any] | None = None,
) -> PipeslamConfig:
    """Resolve a configuration: ``base`` (e.g. a mission.yaml), then ``files``, then ``overrides``.

    Raises :class:`ConfigError` naming the file and dotted key at fault.
    """
    data: dict[str, Any] = dict(base or {})
    source = "config"
    for path in files:
        path = Path(path)
        data = deep_merge(data, read_yaml_mapping(path))
        source = str(path)
    override_list = list(overrides)
    for text in override_list:
        data = deep_merge(data, parse_override(text))
    if override_list:
        source = f"{source} with --set"
    try:
        return PipeslamConfig.model_validate(data)
    except ValidationError as err:
        raise ConfigError(describe_validation_error(err, source)) from err


def validate_section(model: type[BaseModel], data: Mapping[str, Any], source: str) -> Any:
    """Validate ``data`` against one section model, as :func:`load_config` does."""
    try:
        return model.model_validate(dict(data))
    except ValidationError as err:
        raise ConfigError(describe_validation_error(err, source)) from err


def config_to_yaml(config: BaseModel) -> str:
    """The resolved configuration as YAML, sections in declaration order."""
    return yaml.safe_dump(config.model_dump(mode="json"), sort_keys=False, default_flow_style=None)


if __name__ == "__main__":  # regenerate configs/default.yaml
    print("# pipeslam defaults (generated from pipeslam/config.py; a test keeps them equal)")
    print(config_to_yaml(PipeslamConfig()), end="")
