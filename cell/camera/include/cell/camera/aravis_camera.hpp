#pragma once
// A GigE Vision / USB3 Vision camera through Aravis 0.8, free-running in Mono8.
//
// open() finds the camera (discovery broadcasts on every interface: tests run in a private network
// namespace), sets pixel format, region, exposure, gain and frame rate, checking first that the
// camera offers each one and that the value is in its range, then starts a stream of
// `buffer_count` buffers. grab() returns only buffers Aravis reports as complete (status SUCCESS),
// copied into the Frame before the buffer goes back to Aravis to be refilled. Incomplete buffers
// are counted by status and discarded.
//
// Faults: a killed GigE camera simply stops sending and Aravis says nothing until its heartbeat
// gives up ("control-lost", seconds later, from Aravis's own thread). So grab() keeps its own
// watchdog: no frame for `frame_timeout` -> IoCode::timeout "camera 'X' silent for N ms"; after
// control-lost grab() returns IoCode::unavailable at once. The cell recovers with close() + open()
// on the same object. The wait in grab() runs on the injected clock, which must be a real clock
// (SteadyClock) for a real camera.
//
// Threads: open/grab/close/counters from one thread; control-lost may arrive from any thread.
#include <cstdint>
#include <memory>
#include <string>

#include "cell/camera/camera.hpp"
#include "plc_io/clock.hpp"

namespace cell::camera {

// Where a Frame's exposure time comes from. Either way the result is a host receive time on the
// cell's clock minus receive_latency minus half the exposure time.
enum class TimestampSource {
  receive,  // host time the frame's first packet arrived: works with every camera, carries the
            // network's jitter
  device,   // the camera's own timestamp mapped onto the host (DeviceClockMapper): the receive time
            // the frame would have had with the least delay seen lately, without the jitter
};

struct AravisCameraConfig {
  std::string device_id;  // Aravis device id ("<vendor>-<model>-<serial>"); empty = first found
  int offset_x = 0;       // region of interest on the sensor, pixels
  int offset_y = 0;
  int width = 640;
  int height = 480;
  double frame_rate_hz = 30.0;
  double exposure_time_us = 1000.0;
  double gain_db = 0.0;
  int buffer_count = 8;  // stream buffers: frames Aravis can hold while grab() is late
  plc_io::TimeNs frame_timeout = plc_io::ns_from_ms(500);  // watchdog: silence before a fault
  TimestampSource timestamp_source = TimestampSource::receive;
  // Exposure end to the frame's first packet at the host (readout + transfer), measured once at
  // calibration; 0 leaves the stamps late by that much.
  plc_io::TimeNs receive_latency = 0;
};

// Empty when valid, else one sentence naming the key (relative to the camera's config section).
std::string check_config(const AravisCameraConfig& config);

struct AravisCounters {
  std::uint64_t frames_ok = 0;
  // Buffers Aravis returned incomplete, by status; none of them reached a caller.
  std::uint64_t buffer_timeout = 0;          // ARV_BUFFER_STATUS_TIMEOUT
  std::uint64_t buffer_missing_packets = 0;  // ARV_BUFFER_STATUS_MISSING_PACKETS
  std::uint64_t buffer_wrong_packet_id = 0;  // ARV_BUFFER_STATUS_WRONG_PACKET_ID
  std::uint64_t buffer_size_mismatch = 0;    // ARV_BUFFER_STATUS_SIZE_MISMATCH
  std::uint64_t buffer_aborted = 0;          // ARV_BUFFER_STATUS_ABORTED
  std::uint64_t buffer_other = 0;            // cleared, filling, unknown
  std::uint64_t wrong_format = 0;            // complete, but not the Mono8 image asked for
  std::uint64_t grab_timeouts = 0;           // grab() calls that returned timeout
  std::uint64_t watchdog_trips = 0;          // silences of frame_timeout or longer
  std::uint64_t control_lost = 0;            // "control-lost" signals received
  std::uint64_t opens = 0;                   // successful open() calls
  std::uint64_t stream_underruns = 0;        // Aravis: a frame arrived with no free buffer
};

class AravisCamera final : public Camera {
 public:
  AravisCamera(AravisCameraConfig config, plc_io::Clock& clock);
  ~AravisCamera() override;

  std::string name() const override;
  plc_io::IoStatus open() override;
  void close() override;
  CameraInfo info() const override;
  plc_io::IoStatus grab(Frame& out, plc_io::TimeNs timeout) override;

  AravisCounters counters() const;
  // What Aravis reports for the open camera ("<vendor> <model> serial <n>"); empty when closed.
  std::string device_description() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cell::camera
