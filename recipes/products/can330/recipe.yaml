# Taught by `cell teach`; see README.md.
schema_version: 1
name: "can330"
number: 1
match:
  method: ncc
  min_score: 0.938
  angle_min_deg: -8.763842683261538
  angle_max_deg: 8.763842683261538
  scale_min: 1
  scale_max: 1
  pyramid_levels: 0
size:
  x_mm: 57
  y_mm: 95
  tolerance_mm: 1
defect:
  threshold: 24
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
