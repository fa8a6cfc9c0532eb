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
  lidar: {sor_enabled: true, sor_neighbors: 16, sor_std_ratio: 3.0, sor_voxel_m: 0.0,
    sor_cell_m: 0.02, voxel_m: 0.01, scan_max_points: 0, deskew: true, deskew_knots: 16,
    keyframe_distance_m: 0.1, keyframe_rotation_deg: 5.0, keyframe_time_s: 1.0, range_sigma_m: 0.02,
    beam_divergence_deg: 0.28, wall_band_sigma: 3.0, wall_band_min_m: 0.01, fit_min_points: 200,
    fit_max_points: 5000, bend_angle_deg: 2.0, sector_outside_deg: 45.0, end_fraction: 0.05,
    max_correspondence_m: 0.05, robust_kernel_m: 0.02, max_iterations: 30, icp_tolerance_chi2: 0.1,
    normal_radius_m: 0.05, information_patch_m: 0.1, feature_bias_rel: 1.0, source_voxel_m: 0.03,
    icp_prior_sigma_m: 0.01, icp_prior_sigma_deg: 0.5, local_map_keyframes: 5, local_map_voxel_m: 0.01}
  ring: {sigma_rc_px: 0.3, min_valid_points: 20, deviation_sigma: 4.0, deviation_min_m: 0.001,
    history_frames: 5, tilt_prior_sigma_deg: 5.0, fit_ovality: false, fit_max_iterations: 30,
    keyframe_fit_max_points: 1500}
estimator:
  keyframe_distance_m: 0.03
  keyframe_max_interval_s: 2.0
  online_lag_m: 1.5
  encoder_scale_sigma_rel: 0.02
  encoder_direction_sigma_deg: 3.0
  encoder_sigma_rel: 0.003
  encoder_sigma_floor_m: 0.0003
  nonholonomic_sigma_rel: 0.1
  gyro_sigma_rad_per_m: 0.003
  gyro_sigma_floor_rad: 0.0002
  attitude_sigma_deg: 0.15
  attitude_correlation_m: 0.5
  attitude_drift_deg_per_min: 0.1
  heading_drift_deg_per_min: 0.3
  accel_gravity: true
  accel_bias_sigma_m_s2: 0.05
  accel_sigma_floor_deg: 0.01
  first_pose_sigma_yaw_deg: 0.1
  encoder_kernel: cauchy
  icp_information_scale: 0.5
  icp_check_keyframes: 15
  icp_cylinder_blind_only: true
  axis_window_m: [0.0, 1.5]
  axis_sigma_scale: 3.0
  axis_sigma_floor_m: 0.0002
  axis_sigma_floor_deg: 0.05
  radius_sigma_scale: 1.0
  radius_sigma_correlated_m: 2.0e-06
  radius_sigma_systematic_m: 5.0e-06
  keyframe_jitter_m: 0.0003
  axis_max_sigma_deg: 3.0
  axis_max_misfit: 2.5
  bend_torus: true
  bend_max_points: 300
  bend_max_misfit: 1.5
  bend_sigma_scale: 3.0
  piece_max_angle_deg: 0.5
  piece_max_length_m: 5.0
  joint_max_deflection_deg: 10.0
  joint_sigma_deflection_deg: 5.0
  joint_sigma_offset_m: 0.005
  map_voxel_m: 0.005
  pipe_end: true
  pipe_end_band_rel: 0.2
  pipe_end_tail_points: 8
  pipe_end_sectors: 12
  pipe_end_min_sectors: 8
  pipe_end_min_points: 20
  pipe_end_sigma_floor_m: 0.0015
  pipe_end_sigma_cross_m: 0.05
  pipe_end_gate_m: 0.1
  axial_links: true
  axial_bin_m: 0.0025
  axial_threshold: 1.5
  axial_search_m: 0.25
  axial_min_score: 25.0
  axial_max_ratio: 0.45
  axial_sigma_scale: 4.0
  axial_sigma_floor_m: 0.0003
  axial_min_baseline_m: 0.5
  axial_max_baseline_m: 1.35
  axial_min_overlap_m: 0.3
  axial_max_links: 3
  axial_kernel_width: 3.0
  slip_hypotheses: true
analysis: {profile_step_m: 0.1, station_step_m: 0.05, centerline_slice_m: null, centerline_smooth_slices: 5,
  centerline_iterations: 4, wall_harmonics: 2, min_points_per_slice: 30, grid_step_m: 0.02,
  grid_clock_deg: 5.0, reference_iterations: 2, reference_slices: 7, detect_depth_m: 0.003,
  noise_factor: 5.0, region_factor: 2.5, min_component_cells: 3, obstacle_min_slope: 1.0,
  dent_max_width_deg: 120.0, deposit_min_length_m: 0.3, deposit_clock_tolerance_deg: 60.0,
  joint_max_length_m: 0.04, joint_bin_m: 0.01, joint_min_fraction: 0.25, joint_min_width_deg: 210.0,
  joint_min_excess: 0.04, joint_view_cell_m: 0.05, junction_min_width_deg: 20.0, junction_min_length_m: 0.05,
  junction_min_depth_m: 0.02, bend_min_angle_deg: 5.0, segment_max_length_m: 3.0,
  bend_min_curvature_per_m: 0.05, bend_window_m: null, end_min_travel_m: 0.2}
report:
  colormap: cividis
  deviation_range_m: 0.02
  extra_cloud_formats: []
  max_plot_points: 30000
  max_sections: 12
