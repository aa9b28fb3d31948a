# Field Robot Event-like maize: 12 rows 0.75 m apart, 10 m long, plants every 0.15 m with
# ±2 cm jitter and gaps of up to 10 plants, and a small robot with its own parameters:
# single-line distance of half the row spacing, an intercept-switch bound scaled to the
# spacing and a gentler turn speed.
vehicle:
  body_length: 0.6
  body_width: 0.4
  track_width: 0.34
  wheel_radius: 0.08
  max_wheel_speed: 0.6
navigation:
  single_line_distance: 0.375  # half the 0.75 m row spacing (default: half of 3 m)
  intercept_switch_min: 0.125  # the document's 0.5 m scaled by 0.75 / 3
  # Turn Mid moves ~1 cm per cycle: a |b| jump above 0.4 m is another row (0.75 m apart),
  # seen while the tracked row flickered out, and must not become the stored intercept.
  intercept_update_max_jump: 0.4
  end_of_row_margin: 0.3  # above the 0.15 m plant spacing, scaled to the small body
  # Up to 10 plants missing at a row's end make it end early: the corridor ends when both
  # rows have ended, else the turn cuts through the longer row.
  end_of_row_rule: all
  turn_speed: 0.2  # gentler turns for the small robot between close rows
  # Turn Mid switches 0.37-0.53 m across (odometry): a switch before 0.3 m is a noisy fit of
  # a distant row; a row missing its first plants is out of LiDAR reach from the headland,
  # so switch at the latest after 0.55 m (a row is 0.75 m).
  turn_mid_min_offset: 0.3
  turn_mid_max_offset: 0.55
  # Beyond one spacing a line is the next row out, seen through a gap in the near row: no
  # position from it in a pass, and Turn Mid does not store it.
  pass_line_max_distance: 0.75
gate:
  max_acceleration: 1.0
field:
  rows: 12
  spacing: 0.75
  length: 10.0
  plant_spacing: 0.15
  plant_jitter: 0.02
  gap_probability: 0.01
  max_gap_plants: 10
  stem_radius: 0.01
  seed: 3
sensor:
  # Above the 0.15 m plant spacing, below the 0.75 m row spacing (the row ends are no row);
  # gaps of up to 10 plants split a line into runs that still make one row.
  line_max_gap: 0.5
  range: 2.0
  noise: 0.01
  rate_hz: 40
plant:
  start_x: -0.3
  start_y: 0.375
