# The line file the installed service runs (/etc/cell/line.yaml): the simulated line in real time,
# forever, with its records in /var/lib/cell and the HMI on port 8080. Edit it for a real line
# (every key: /usr/share/doc/cell/line.md) and `systemctl restart cell`.
line:
  name: sim-line

camera:
  kind: sim
  width_px: 640
  height_px: 480

calibration:
  px_per_mm: 3.0

recipes:
  library: /usr/share/cell/recipes

reject:
  arm_x_mm: 300
  latency_ms: 15
  strike_tolerance_mm: 1.0

reject_output:
  kind: sim
  pulse_ms: 20

confirm_input:
  kind: sim
  window_ms: 150

encoder:
  kind: sim

plc:
  enabled: true
  port: 1502

records:
  db: /var/lib/cell/records.db

hmi:
  enabled: true
  bind: 0.0.0.0
  port: 8080

mqtt:
  enabled: false
  queue_dir: /var/lib/cell/mqtt-queue

loop:
  clock: wall

sim:
  products: [can, gear]
  can_recipe: can330
  gear_recipe: gear20
  parts: 100
  speed_mm_s: 40
  defect_rate: 0.25
  seed: 1
  rounds: 0
