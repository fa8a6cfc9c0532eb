# 1 km of 200 mm PVC for scale, recorded with the laser-ring rig so the data stays
# small.  `--set length_m=10|100|1000` shortens it (the last straight is resized).
name: long
description: 1 km of 200 mm jointed PVC with two gentle bends, ring rig
sensor: ring
length_m: 1000.0
pipe:
  diameter_m: 0.2
  pieces:
    - {kind: straight, length_m: 300.0, joint_spacing_m: 6.0, joint: {gap_m: 0.005, gap_depth_m: 0.005, deflection_deg: 0.5}}
    - {kind: bend, angle_deg: 15, radius_m: 3.0, direction_clock_deg: 90}
    - {kind: straight, length_m: 300.0, joint_spacing_m: 6.0, joint: {gap_m: 0.005, gap_depth_m: 0.005, deflection_deg: 0.5}}
    - {kind: bend, angle_deg: 15, radius_m: 3.0, direction_clock_deg: 270}
    - {kind: straight, length_m: 398.0, joint_spacing_m: 6.0, joint: {gap_m: 0.005, gap_depth_m: 0.005, deflection_deg: 0.5}}
  anomalies:
    - {kind: dent, station_m: 5.0, clock_deg: 45, depth_m: 0.008, length_m: 0.1, width_deg: 30}
    - {kind: deposit, station_m: 150.0, clock_deg: 180, depth_m: 0.02, length_m: 2.0}
    - {kind: obstacle, station_m: 720.0, clock_deg: 180, depth_m: 0.03, length_m: 0.05, width_deg: 60}
  surface: {reflectivity: 0.7, specular: 0.2}
  seed: 5
robot:
  start_m: 0.3
  end_margin_m: 0.5
  speed_mps: 0.3
  standstill_s: 2.0
  base_height_m: 0.1
  roll_amplitude_deg: 2.0
  roll_period_m: 25.0
ring:
  extrinsic: {xyz: [0.12, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0]}
  rate_hz: 15
  focal_px: 200.0
  cone_half_angle_deg: 30.0
  baseline_m: 0.06
  center_px: [0.0, 0.0]
  shadow_sectors_deg: [[85, 95]]
imu:
  rate_hz: 100
encoder:
  rate_hz: 20
  ticks_per_m: 12026.25
  scale_error: 0.005
  slips:
    - {station_m: 400.0, slip_m: 0.1, duration_s: 1.0}
