# The PIRATE thesis set-up: 118 mm PVC, laser-ring rig at 15 Hz, encoder
# 12026.25 ticks/m, an Xsens-like IMU; an obstacle, a 90° elbow, a sleeve gap
# and a T-junction.  The robot clamps to the wall, so its base rides on the axis.
name: pirate
description: 118 mm PVC with ring rig; obstacle, 90° elbow, sleeve gap, T-junction
sensor: ring
pipe:
  diameter_m: 0.118
  pieces:
    - {kind: straight, length_m: 1.6}
    - {kind: bend, angle_deg: 90, radius_m: 0.177, direction_clock_deg: 270}
    - {kind: straight, length_m: 1.0}
    - {kind: junction, length_m: 0.3, branch_diameter_m: 0.118, branch_clock_deg: 90, branch_depth_m: 0.4}
    - {kind: straight, length_m: 1.2}
  joints:
    - {station_m: 0.9, gap_m: 0.006, gap_depth_m: 0.004}
  anomalies:
    - {kind: obstacle, station_m: 1.35, clock_deg: 180, depth_m: 0.02, length_m: 0.04, width_deg: 70}
  surface: {reflectivity: 0.7, specular: 0.2}
robot:
  start_m: 0.25
  end_margin_m: 0.35
  speed_mps: 0.05
  ramp_s: 0.8
  standstill_s: 2.0
  stops:
    - {station_m: 1.2, duration_s: 3.0}
  base_height_m: 0.059
  roll_deg: 0.0
  roll_amplitude_deg: 3.0
  roll_period_m: 1.5
  wobble_m: 0.0003
  wobble_deg: 0.2
ring:
  extrinsic: {xyz: [0.09, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0]}
  rate_hz: 15
  focal_px: 200.0
  cone_half_angle_deg: 30.0
  baseline_m: 0.04
  center_px: [1.5, -0.8]
  n_angles: 360
  noise_px: 0.15
  shadow_sectors_deg: [[84, 96], [264, 276]]
imu:
  rate_hz: 100
  extrinsic: {xyz: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0]}
encoder:
  ticks_per_m: 12026.25
  scale_error: 0.006
