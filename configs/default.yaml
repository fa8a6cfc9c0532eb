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
frontend: {}
estimator: {}
analysis: {profile_step_m: 0.1}
report: {colormap: cividis}
