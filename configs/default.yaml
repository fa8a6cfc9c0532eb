# pipeslam defaults (generated from pipeslam/config.py; a test keeps them equal)
reader: {on_time_backwards: skip}
lidar:
  topic: null
  extrinsic:
    xyz: [0.0, 0.0, 0.0]
    rpy_deg: [0.0, 0.0, 0.0]
  min_range_m: 1.0
  max_range_m: 8.0
  keep_tags: [0]
imu:
  topic: null
  extrinsic:
    xyz: [0.0, 0.0, 0.0]
    rpy_deg: [0.0, 0.0, 0.0]
encoder: {topic: null, wheel_radius_m: null, ticks_per_m: 12026.25}
ring:
  topic: null
  focal_px: null
  cone_half_angle_deg: null
  baseline_m: null
  center_px: [0.0, 0.0]
  invalid_value: 100.0
  extrinsic:
    xyz: [0.0, 0.0, 0.0]
    rpy_deg: [0.0, 0.0, 0.0]
camera: {topic: null}
pipe: {nominal_diameter_m: null}
frontend:
  lidar: {sor_enabled: true, sor_neighbors: 16, sor_std_ratio: 3.0, voxel_m: 0.01,
    deskew: true, deskew_knots: 16, keyframe_distance_m: 0.1, keyframe_rotation_deg: 5.0,
    keyframe_time_s: 1.0, range_sigma_m: 0.02, beam_divergence_deg: 0.28, wall_band_sigma: 3.0,
    wall_band_min_m: 0.01, fit_min_points: 200, bend_angle_deg: 2.0, sector_outside_deg: 45.0,
    end_fraction: 0.05, max_correspondence_m: 0.05, robust_kernel_m: 0.02, max_iterations: 30,
    normal_radius_m: 0.05, local_map_keyframes: 5, local_map_voxel_m: 0.01}
  ring: {sigma_rc_px: 0.3, min_valid_points: 20, deviation_sigma: 4.0, deviation_min_m: 0.001,
    history_frames: 5, tilt_prior_sigma_deg: 5.0, fit_max_iterations: 30}
estimator: {}
analysis: {profile_step_m: 0.1}
report: {colormap: cividis}
