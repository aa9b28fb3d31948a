# A vineyard block: 6 rows 2.5 m apart, 30 m long, vines every 1.0 m with some missing.
vehicle:
  body_length: 1.6
  body_width: 0.8
  track_width: 0.7
  wheel_radius: 0.25
  max_wheel_speed: 1.0
navigation:
  single_line_distance: 1.25
  intercept_switch_min: 0.42
field:
  rows: 6
  spacing: 2.5
  length: 30.0
  plant_spacing: 1.0
  plant_jitter: 0.05
  gap_probability: 0.03
  max_gap_plants: 2
  stem_radius: 0.05
  seed: 7
sensor:
  range: 5.0
  noise: 0.01
  rate_hz: 20
plant:
  start_x: -0.5
  start_y: 1.25
