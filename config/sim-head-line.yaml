# The simulated line with the seed's arrangement: its one camera, the inspection camera, sits on
# the simulated pan/tilt head. The head follows accepted parts downstream and comes home before
# the next part enters the view (head.return_margin_s); a frame is inspected only with the head at
# home (head.home_tolerance_deg), and a part that left unjudged while the head was away is rejected
# as not inspected and counted (unjudged_while_away). Otherwise the same line as sim-line.yaml:
# `cell run --line config/sim-head-line.yaml --product gear` (--head region_division for the
# seed's law). Every key: docs/line.md.
line:
  name: sim-head-line

camera:
  kind: sim
  width_px: 640
  height_px: 480
  frame_rate_hz: 0          # the lowest that gives every part four whole views, at least 10 Hz

calibration:
  px_per_mm: 3.0            # the simulated camera's scale; the optical axis at the image centre

recipes:
  library: ../recipes/products

reject:
  arm_x_mm: 300
  latency_ms: 15            # the cell knows its arm's latency (the simulated arm's is sim.arm_latency_ms)
  strike_tolerance_mm: 1.0

reject_output:
  kind: sim
  pulse_ms: 20

confirm_input:
  kind: sim
  window_ms: 150

encoder:
  kind: sim

loop:
  clock: virtual            # as fast as the CPU allows; `cell run --real-time` runs on the wall clock

sim:
  products: [can, gear]
  can_recipe: can330
  gear_recipe: gear20
  parts: 100
  speed_mm_s: 40
  defect_rate: 0.25
  seed: 1
  noise_sigma: 2
  arm_latency_ms: 15

head:
  kind: sim
  arrangement: inspection_on_head
  law: predictive
  home_tolerance_deg: 0.02
  return_margin_s: 0.05
