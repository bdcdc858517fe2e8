# The simulated line: the seed experiment, 100 cans then 100 gears on a belt at 40 mm/s, 25 % of
# them defective, seen by a 640x480 camera at 3 px/mm, judged by the shipped recipes, struck by the
# simulated arm 300 mm downstream. `cell run` with no options runs this file; every key, its
# default and its range: docs/line.md (`cell line schema`); `cell line check config/sim-line.yaml`
# prints it with every default filled in.
line:
  name: sim-line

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
