# The LiDAR reconstruction paper's laboratory set-up: a 45 cm matte steel pipe,
# about 2.5 m long with an open end, a Livox MID-70 on a slightly skewed robot.
name: lab
description: 45 cm matte steel pipe, 2.5 m, open end, MID-70, robot slightly skewed
sensor: lidar
pipe:
  diameter_m: 0.45
  pieces:
    - {kind: straight, length_m: 2.5}
  surface: {reflectivity: 0.35, specular: 0.1, noise_scale: 1.0, dropout: 0.005}
  end: {kind: open}
robot:
  start_m: 0.3
  travel_m: 1.2
  speed_mps: 0.1
  ramp_s: 1.0
  standstill_s: 1.0
  base_height_m: 0.09
  roll_deg: 1.5
  roll_amplitude_deg: 0.5
  skew_yaw_deg: 2.0
  skew_pitch_deg: -1.0
lidar:
  extrinsic: {xyz: [0.12, 0.0, 0.1], rpy_deg: [0.0, 0.0, 0.0]}
imu:
  rate_hz: 200
  extrinsic: {xyz: [0.0, 0.0, 0.05], rpy_deg: [0.0, 0.0, 0.0]}
encoder:
  ticks_per_m: 20000
  scale_error: 0.004
