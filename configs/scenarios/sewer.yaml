# A 300 mm concrete sewer of 22 m: 2.5 m pipes with deflected and offset joints,
# two dents, a deposit at the invert, one oval pipe, a 15 cm wheel slip, and a
# manhole wall 0.6 m beyond the last pipe.
name: sewer
description: 300 mm jointed concrete sewer, 22 m; deflected joints, dents, deposit, oval pipe, 15 cm slip
sensor: lidar
pipe:
  diameter_m: 0.3
  slope_deg: -0.5
  pieces:
    - {kind: straight, length_m: 7.5, joint_spacing_m: 2.5, joint: {gap_m: 0.01, gap_depth_m: 0.012, deflection_deg: 1.5, offset_m: 0.003}}
    - {kind: straight, length_m: 2.5, ovality: 0.06, ovality_clock_deg: 30}
    - {kind: straight, length_m: 12.0, joint_spacing_m: 2.5, joint: {gap_m: 0.01, gap_depth_m: 0.012, deflection_deg: 1.5, offset_m: 0.003}}
  joints_between_pieces: true
  joint: {gap_m: 0.012, gap_depth_m: 0.012, deflection_deg: 1.0, deflection_clock_deg: 60, offset_m: 0.002, offset_clock_deg: 200}
  anomalies:
    - {kind: dent, station_m: 5.1, clock_deg: 30, depth_m: 0.012, length_m: 0.15, width_deg: 35}
    - {kind: deposit, station_m: 12.0, clock_deg: 180, depth_m: 0.03, length_m: 1.2}
    - {kind: dent, station_m: 16.3, clock_deg: 290, depth_m: 0.02, length_m: 0.2, width_deg: 40}
  surface: {reflectivity: 0.4, specular: 0.0, noise_scale: 1.2, dropout: 0.01}
  end: {kind: wall, distance_m: 0.6}   # the manhole's far wall
  seed: 3
robot:
  start_m: 0.3
  end_margin_m: 0.7
  speed_mps: 0.2
  standstill_s: 2.0
  stops:
    - {station_m: 9.0, duration_s: 4.0}
  base_height_m: 0.06
  roll_deg: 2.0
  roll_amplitude_deg: 2.0
  roll_period_m: 6.0
  skew_yaw_deg: 0.5
lidar:
  extrinsic: {xyz: [0.15, 0.0, 0.09], rpy_deg: [0.0, 0.0, 0.0]}
imu:
  rate_hz: 200
  extrinsic: {xyz: [0.0, 0.0, 0.03], rpy_deg: [0.0, 0.0, 90.0]}
encoder:
  ticks_per_m: 12026.25
  scale_error: 0.008
  slips:
    - {station_m: 14.0, slip_m: 0.15, duration_s: 1.5}
