# A real line with a GigE Vision (or USB3 Vision) camera through Aravis: `cell run --line FILE`.
# `cell cameras` lists the cameras this host sees, with the id to put in camera.id; `cell line check
# FILE` validates this file and prints it with every default filled in. Every key, its unit, default
# and range: docs/line.md. What the host needs for GigE Vision (socket buffer, packet size, its own
# interface for the cameras): cell/camera/README.md.
line:
  name: line-3-cell-1

camera:
  kind: aravis
  id: Basler-acA1300-60gm-21234567   # as `cell cameras` prints it; left out: the first camera found
  pixel_format: Mono8                # Mono10/12 (packed or not) and Bayer are converted to 8-bit gray
  width_px: 1280                     # the region of interest on the sensor
  height_px: 1024
  offset_x_px: 0
  offset_y_px: 0
  frame_rate_hz: 30
  exposure_us: 800                   # short: the belt moves 0.8 mm/ms at 1 m/s
  gain_db: 0
  trigger: free_running              # or software, or hardware on trigger_source (e.g. Line0)
  timeout_ms: 0                      # the frame watchdog: 0 = three frame periods (100 ms at 30 Hz)
  reconnect: true                    # a lost camera is reopened with backoff; the cell stays safe meanwhile
  buffers: 16
  timestamps: device                 # the camera's clock mapped onto the host's: no network jitter
  receive_latency_ms: 0.8            # exposure end to the first packet, measured once
  socket_buffer_bytes: 8388608       # a few frames; raise net.core.rmem_max to at least this
  packet_size_bytes: 8192            # jumbo frames (MTU 9000) on the camera's interface; else 1400
  packet_resend: true
  packet_socket: auto                # the UDP socket where rmem_max lets it hold 3 frames, else Aravis's ring (up to 5 ms a frame)

calibration:
  px_per_mm: 4.0                     # the ideal frame until the line is calibrated;
  # file: calibration.yaml           # then `cell calibrate`'s file: lens, belt frame, reject arm

recipes:
  library: ../recipes/products
  active: gear20

zone:
  trigger_x_mm: -40                  # inspect each part on its first whole view past this line

reject:
  arm_x_mm: 650
  latency_ms: 12
  strike_tolerance_mm: 2

reject_output:
  kind: gpio
  chip: gpiochip0
  line: 17
  pulse_ms: 30

confirm_input:
  kind: gpio
  chip: gpiochip0
  line: 18
  window_ms: 150

encoder:
  kind: quadrature
  chip: gpiochip0
  line_a: 22
  line_b: 23
  mm_per_count: 0.05

plc:
  enabled: true
  bind: 192.0.2.10                   # the PLC network's interface
  port: 502
  allow: [192.0.2.1]                 # only the PLC may write
  watchdog_ms: 300

records:
  db: /var/lib/cell/line-3-cell-1.db
