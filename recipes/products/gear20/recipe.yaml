# Taught by `cell teach`; see README.md.
schema_version: 1
name: "gear20"
number: 2
match:
  method: ncc
  min_score: 0.916
  angle_min_deg: -180
  angle_max_deg: 180
  scale_min: 1
  scale_max: 1
  pyramid_levels: 0
size:
  x_mm: 20
  y_mm: 20.33
  tolerance_mm: 1
defect:
  threshold: 28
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
