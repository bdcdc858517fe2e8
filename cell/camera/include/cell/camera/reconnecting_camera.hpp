#pragma once
// Reconnection for a live camera, as a wrapper any backend goes into (Aravis, V4L2): the loop
// keeps calling grab() and never reopens a camera itself.
//
// grab() forwards to the camera while it streams. When the camera is lost (grab() says
// unavailable, e.g. Aravis's control-lost) or has given no complete frame for
// `reopen_after_silence` (a killed GigE camera only goes silent), the wrapper hands the camera to
// its own thread, which closes it (this can block for seconds on a dead GigE camera) and reopens
// it with exponential backoff (first_delay, doubling up to max_delay) until it streams again.
// Meanwhile grab() waits at most its timeout and returns IoCode::unavailable naming the fault and
// the attempts, so the loop stays in its safe state and keeps serving its deadlines; once the
// camera streams again grab() returns its frames. The camera is only ever used by one thread at a
// time: the caller's while it streams, the reconnecting thread while it is down.
//
// Time is the host's steady clock: this is for real cameras, not for virtual-time simulation.
#include <memory>
#include <string>

#include "cell/camera/camera.hpp"
#include "plc_io/clock.hpp"

namespace cell::camera {

struct ReconnectPolicy {
  plc_io::TimeNs reopen_after_silence = plc_io::ns_from_ms(1000);
  plc_io::TimeNs first_delay = plc_io::ns_from_ms(100);  // before the first reopen attempt
  plc_io::TimeNs max_delay = plc_io::ns_from_ms(5000);   // the backoff's ceiling
};

// Empty when valid, else one sentence naming the key.
std::string check_config(const ReconnectPolicy& policy);

class ReconnectingCamera final : public Camera {
 public:
  ReconnectingCamera(std::unique_ptr<Camera> camera, ReconnectPolicy policy = {});
  ~ReconnectingCamera() override;

  std::string name() const override;
  // Opens the camera on the caller's thread. If it is not there (any failure but a configuration
  // error), the failure is returned and reconnection goes on in the background: the cell may
  // start in its safe state and leave it when the camera appears.
  plc_io::IoStatus open() override;
  void close() override;
  CameraInfo info() const override;
  plc_io::IoStatus grab(Frame& out, plc_io::TimeNs timeout) override;
  bool at_end() const override;
  // The camera's own figures as of its last grab (or reopen), with reconnects and
  // reconnect_attempts filled in.
  CameraStats stats() const override;
  plc_io::IoStatus software_trigger() override;

  bool streaming() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cell::camera
