# Taught by `cell teach`; see README.md.
schema_version: 1
name: "can330"
number: 1
match:
  method: ncc
  min_score: 0.935
  angle_min_deg: -7.952088417367925
  angle_max_deg: 7.952088417367925
  scale_min: 1
  scale_max: 1
  pyramid_levels: 0
size:
  x_mm: 65.67
  y_mm: 112.67
  tolerance_mm: 14.01
defect:
  threshold: 20
  min_area_mm2: 1
reasons:
  no_match: true
  low_score: true
  defect: true
  size: true
max_parts_in_view: 4
template:
  image: "template.png"
  mask: "mask.png"
  px_per_mm: 3
