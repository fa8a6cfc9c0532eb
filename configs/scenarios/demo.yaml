# The built-in mission of `pipeslam demo`: 3.5 m of 300 mm pipe with one
# deflected joint, a dent and a deposit, seen by a MID-70 LiDAR.
name: demo
description: 3.5 m of 300 mm pipe, one deflected joint, a dent and a deposit (LiDAR)
sensor: lidar
pipe:
  diameter_m: 0.3
  pieces:
    - {kind: straight, length_m: 3.5}
  joints:
    - {station_m: 1.6, gap_m: 0.012, gap_depth_m: 0.012, deflection_deg: 2.0, deflection_clock_deg: 90, offset_m: 0.002}
  anomalies:
    - {kind: dent, station_m: 1.1, clock_deg: 60, depth_m: 0.015, length_m: 0.15, width_deg: 40}
    - {kind: deposit, station_m: 2.3, clock_deg: 180, depth_m: 0.025, length_m: 0.5}
  surface: {reflectivity: 0.45, specular: 0.05, dropout: 0.005}
robot:
  start_m: 0.3
  travel_m: 2.0
  speed_mps: 0.25
  standstill_s: 1.0
  base_height_m: 0.06
  roll_deg: 1.0
  skew_yaw_deg: 1.0
lidar:
  extrinsic: {xyz: [0.15, 0.0, 0.09], rpy_deg: [0.0, 0.0, 0.0]}
imu:
  rate_hz: 200
encoder:
  ticks_per_m: 12026.25
