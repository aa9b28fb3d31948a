# A vineyard block: 6 rows 2.5 m apart, 30 m long, vines every 1.0 m with some missing.
vehicle:
  body_length: 1.6
  body_width: 0.8
  track_width: 0.7
  wheel_radius: 0.25
  max_wheel_speed: 1.0
navigation:
  # End of row only once the last vine is farther behind than a vine spacing (1 m) beyond the
  # body: stems beside the body are in neither LiDAR's view.
  end_of_row_margin: 1.2
  # A missing vine next to an end post hides the row's end from the LiDARs (the post stands
  # beside the body): the corridor ends when both rows have ended, not one.
  end_of_row_rule: all
  # A post hidden beside the body makes the measured row end jump ~2.3 m in one cycle (the next
  # vine seen is 2 m past it when the vine next to the post is missing): dead-reckon instead.
  end_of_row_max_jump: 1.0
  # In the headland a line joining vines of two rows seen end-on can give a false θ for one
  # cycle (seed 10: −61° after 13° of rotation): trust θ only after half the angle by odometry.
  turn_begin_min_rotation: 0.5
  single_line_distance: 1.25  # half the 2.5 m row spacing
  intercept_switch_min: 0.42  # the document's 0.5 m scaled by 2.5 / 3
  # Turn Mid moves ~1 cm per cycle: a |b| jump above 1 m is the next row out, seen while the
  # tracked row flickered out, and must not become the stored intercept.
  intercept_update_max_jump: 1.0
field:
  rows: 6
  spacing: 2.5
  length: 30.0
  plant_spacing: 1.0
  plant_jitter: 0.05
  gap_probability: 0.03
  max_gap_plants: 2
  # Trellis anchor posts at both row ends: missing vines never shorten a row.
  end_posts: true
  stem_radius: 0.05
  seed: 7
sensor:
  # Vines stand ±5 cm off the row line and are 10 cm thick: 6 cm would split the rows.
  line_inlier_threshold: 0.15
  # Above the 1 m vine spacing, below the 2.5 m row spacing (the row ends are no row).
  line_max_gap: 1.5
  # Seen end-on from the headland, a row with missing vines shows lone vines 2-3 m apart
  # (occlusion, gaps of 2 vines); a line through two vines meets no other row within 3.5 m.
  line_lone_stem_gap: 3.5
  # An outdoor LiDAR for vineyards (10-25 m class); 5 m barely reaches the rows from the
  # headland, where the turns must still see them.
  range: 8.0
  noise: 0.01
  rate_hz: 20
plant:
  start_x: -0.5
  start_y: 1.25
