# Field I/O for `cell run --io FILE`: which reject output, reject confirmation input and belt
# encoder the cell drives. A section left out is the simulator's twin (what `cell run` uses
# without --io). Each section's `kind` picks the backend; only that backend's keys are allowed.
# These are the line file's three field-I/O sections (docs/line.md has every key, unit, default
# and range); `cell run --io FILE` takes them alone, over the line file's.

# The reject arm's output: sim | gpio | modbus_coil | none
reject_output:
  kind: modbus_coil
  host: 127.0.0.1          # the remote I/O device
  port: 502
  unit: 1
  address: 0               # coil, 0-based
  pulse_ms: 30             # how long the coil is held active
  # kind: gpio
  # chip: gpiochip0        # name, path, label or number
  # line: 17
  # active_low: false
  # pulse_ms: 30

# The reject confirmation sensor: sim | gpio | modbus_input | none
confirm_input:
  kind: modbus_input       # a discrete input on the same remote I/O
  host: 127.0.0.1
  port: 502
  unit: 1
  address: 0               # discrete input, 0-based
  window_ms: 150           # from the pulse to the latest acceptable confirmation

# Belt travel: sim | quadrature | modbus_counter | configured_speed
encoder:
  kind: modbus_counter
  host: 127.0.0.1
  port: 502
  unit: 1
  address: 10              # holding register(s) of the counter, 0-based
  bits: 32                 # 16: one register; 32: two
  word_order: high_first
  mm_per_count: 0.05
  # kind: quadrature
  # chip: gpiochip0
  # line_a: 5
  # line_b: 6
  # mm_per_count: 0.05
  # kind: configured_speed
  # speed_mm_s: 40
