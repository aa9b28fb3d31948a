# The document's turn pattern to the letter: always turn left. After a backward pass the
# left turn leads back towards −y, so the robot shuttles between the first two corridors
# (SPEC §3, "known defect"). Stops after 4 passes to show it.
navigation:
  turn_pattern: left-only
field:
  rows: 4
  spacing: 3.0
  length: 8.7
  plant_spacing: 0.3
  seed: 1
operator:
  row_count: 4
