# The geometry of the source document (SPEC §5): 4 rows 3 m apart, plants every 0.3 m over
# 8.7 m, a 2.0 × 1.0 m body, LiDARs 180°, 0.1–4 m, 40 Hz, σ = 1 cm.
# Differs from the runtime defaults only where stated, with the reason.
field:
  rows: 4
  spacing: 3.0
  length: 8.7
  plant_spacing: 0.3
  seed: 1
sensor:
  range: 4.0
  fov: 3.141592653589793
  noise: 0.01
  rate_hz: 40
