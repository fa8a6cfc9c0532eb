# 20 m of clean, straight 300 mm pipe: no joints, no anomalies (a LiDAR baseline).
name: clean
description: 20 m of clean straight 300 mm pipe, LiDAR
sensor: lidar
pipe:
  diameter_m: 0.3
  pieces:
    - {kind: straight, length_m: 20.0}
  surface: {reflectivity: 0.45, specular: 0.0}
robot:
  start_m: 0.3
  end_margin_m: 0.7
  speed_mps: 0.2
  standstill_s: 2.0
  base_height_m: 0.06
lidar:
  extrinsic: {xyz: [0.15, 0.0, 0.09], rpy_deg: [0.0, 0.0, 0.0]}
imu:
  rate_hz: 200
encoder:
  ticks_per_m: 12026.25
