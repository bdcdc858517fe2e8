#pragma once
// A GigE Vision / USB3 Vision camera through Aravis 0.8, delivering 8-bit gray.
//
// open() finds the camera (discovery broadcasts on every interface: tests run in a private network
// namespace), sets pixel format, region, trigger, exposure, gain and frame rate, checking first
// that the camera offers each one and that the value is in its range, then starts a stream of
// `buffer_count` buffers. Pixel formats: Mono8, Mono10/12/14/16 (unpacked, GigE Vision packed and
// PFNC "p"), Bayer 8/10/12 (see pixel_format.hpp), all converted to 8-bit gray.
//
// Only buffers Aravis reports as complete (status SUCCESS) become a Frame, converted into a fresh
// image before the buffer goes back to Aravis. An incomplete buffer (missing packets, timeout,
// size mismatch...) or one that is not the image asked for makes grab() return kCorruptFrame at
// once, naming the status; it is counted (stats().frames_corrupt) and never returned as a frame.
//
// Faults: a killed GigE camera simply stops sending and Aravis says nothing until its heartbeat
// gives up ("control-lost", seconds later, from Aravis's own thread). So grab() keeps its own
// watchdog: no frame for `frame_timeout` -> IoCode::timeout "camera 'X' silent for N ms"; after
// control-lost grab() returns IoCode::unavailable at once. Under a software trigger the watchdog
// only runs while a trigger is unanswered; under a hardware trigger it runs always (set
// frame_timeout above the longest gap between triggers). Recovery is close() + open() on the same
// object; ReconnectingCamera does that off the caller's thread with backoff. close() of a GigE
// camera that is gone blocks for seconds (Aravis retries its last register writes 5 x 500 ms), so
// never call it from the actuation path. The wait in grab() runs on the injected clock, which must
// be a real clock (SteadyClock) for a real camera.
//
// Threads: open/grab/close/stats/software_trigger from one thread; control-lost may arrive from
// any thread.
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

// How a GigE Vision stream is read (the line file's camera.packet_socket: auto, true, false).
enum class StreamReader {
  automatic,    // the UDP socket where the kernel lets its receive buffer hold kSocketFramesNeeded
                // frames (net.core.rmem_max), else the packet ring
  packet_ring,  // Aravis's AF_PACKET ring where it may (root or CAP_NET_RAW): hands a frame over
                // in 2 MiB blocks, a block that is not full only after 5 ms, so up to 5 ms a frame
  udp_socket,   // a plain UDP socket: a system call per packet, no such wait, but packets are lost
                // once its receive buffer is full
};

// The UDP socket is chosen automatically only where its buffer holds this many frames: a frame's
// packets arrive in a burst, and the stream thread may be held off for a while (measured here: up
// to 100 ms on a loaded 2-core machine) while the next frames arrive.
inline constexpr long kSocketFramesNeeded = 3;
// Without socket_buffer_bytes, the UDP socket asks for this many frames (the kernel caps it).
inline constexpr long kSocketFramesAsked = 8;

struct StreamChoice {
  bool udp_socket = false;
  long socket_buffer_bytes = 0;  // asked for the UDP socket; 0: Aravis's own (one payload)
  std::string why;               // one sentence for the log
};

// Pure: which reader a stream of `payload_bytes` frames gets, given the setting, the kernel's
// net.core.rmem_max (-1 when unknown) and the configured buffer (0 = automatic).
StreamChoice choose_stream_reader(StreamReader wanted, long rmem_max_bytes, long payload_bytes,
                                  long socket_buffer_bytes);
// The kernel's cap on a socket's receive buffer (net.core.rmem_max); -1 when it cannot be read.
long kernel_rmem_max_bytes();

enum class TriggerMode {
  free_running,  // the camera exposes at frame_rate_hz
  software,      // one frame per software_trigger()
  hardware,      // one frame per edge on trigger_source (e.g. a photo-eye on Line0)
};

struct AravisCameraConfig {
  std::string device_id;  // Aravis device id ("<vendor>-<model>-<serial>"); empty = first found
  std::string pixel_format = "Mono8";  // a name from supported_pixel_formats()
  int offset_x = 0;                    // region of interest on the sensor, pixels
  int offset_y = 0;
  int width = 640;
  int height = 480;
  double frame_rate_hz = 30.0;  // free-running rate; under a trigger, the expected rate
  double exposure_time_us = 1000.0;
  double gain_db = 0.0;
  TriggerMode trigger = TriggerMode::free_running;
  std::string trigger_source = "Line0";  // hardware trigger input (GenICam TriggerSource)
  int buffer_count = 8;  // stream buffers: frames Aravis can hold while grab() is late
  plc_io::TimeNs frame_timeout = plc_io::ns_from_ms(500);  // watchdog: silence before a fault
  TimestampSource timestamp_source = TimestampSource::receive;
  // Exposure end to the frame's first packet at the host (readout + transfer), measured once at
  // calibration; 0 leaves the stamps late by that much.
  plc_io::TimeNs receive_latency = 0;
  // GigE Vision only. Stream socket receive buffer: 0 = kSocketFramesAsked frames; the kernel
  // caps any request at net.core.rmem_max (stats() shows what it granted).
  int socket_buffer_bytes = 0;
  int packet_size_bytes = 0;  // GVSP packet size: 0 = what Aravis negotiates; keep <= path MTU
  bool packet_resend = true;  // ask the camera to resend missing packets
  // GigE: how the stream is read (StreamReader). Automatic takes the UDP socket where the host's
  // net.core.rmem_max allows a buffer of kSocketFramesNeeded frames, else the ring.
  StreamReader packet_socket = StreamReader::automatic;
  // SCHED_FIFO priority of Aravis's stream thread (it receives the packets); 0 leaves it alone.
  // The cell gives it the frame loop's (loop.realtime_priority). Refused: logged, runs as it is.
  int stream_thread_priority = 0;
};

// Empty when valid, else one sentence naming the key (relative to the camera's config section).
std::string check_config(const AravisCameraConfig& config);
const char* to_string(TriggerMode mode);

class AravisCamera final : public Camera {
 public:
  AravisCamera(AravisCameraConfig config, plc_io::Clock& clock);
  ~AravisCamera() override;

  std::string name() const override;
  plc_io::IoStatus open() override;
  void close() override;
  CameraInfo info() const override;
  plc_io::IoStatus grab(Frame& out, plc_io::TimeNs timeout) override;
  CameraStats stats() const override;
  plc_io::IoStatus software_trigger() override;

  // Incomplete buffers by Aravis status, for diagnosis; with the frames of the wrong size or
  // format and the late ones, their sum is stats().frames_corrupt.
  struct BufferFailures {
    std::uint64_t timeout = 0, missing_packets = 0, wrong_packet_id = 0, size_mismatch = 0,
                  aborted = 0, other = 0, wrong_format = 0;
    std::uint64_t late = 0;  // complete, but older than a frame already delivered
  };
  BufferFailures buffer_failures() const;
  std::uint64_t control_lost_signals() const;
  // What Aravis reports for the open camera ("<vendor> <model> serial <n>"); empty when closed.
  std::string device_description() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cell::camera
