# Taught by `cell teach`; see README.md.
schema_version: 1
name: "can330"
number: 1
match:
  method: ncc
  min_score: 0.937
  angle_min_deg: -8.76024390165463
  angle_max_deg: 8.76024390165463
  scale_min: 1
  scale_max: 1
  pyramid_levels: 0
size:
  x_mm: 66.33
  y_mm: 114.33
  tolerance_mm: 13.99
defect:
  threshold: 26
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
