#pragma once
// GPIO field I/O through libgpiod 1.6 (the character device, /dev/gpiochipN): the reject output
// line, the quadrature encoder on two lines with edge events, and an edge input (the reject
// confirmation sensor). When the process dies the kernel returns lines to their default: wire
// and configure the output so that the default de-energises it (reject_output.hpp: Energise).
#include <atomic>
#include <cstdint>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "plc_io/belt_position.hpp"
#include "plc_io/belt_sources.hpp"
#include "plc_io/confirm_input.hpp"
#include "plc_io/quadrature.hpp"
#include "plc_io/reject_output.hpp"

struct gpiod_chip;
struct gpiod_line;

namespace plc_io {

struct GpioLineConfig {
  std::string chip = "gpiochip0";  // name, path, label or number (gpiod_chip_open_lookup)
  unsigned line = 0;
  bool active_low = false;         // the electrical level that means "active" is low
};

struct GpioQuadratureConfig {
  std::string chip = "gpiochip0";
  unsigned line_a = 0, line_b = 1;
  double mm_per_count = 0.05;      // per quadrature count (4 per encoder line period)
  TimeNs speed_window_ns = ns_from_ms(50);
  TimeNs sample_period_ns = ns_from_ms(2);  // a sample at least this often, edges or not
  BeltHistoryConfig history;
};

std::string validate(const GpioLineConfig& c);
std::string validate(const GpioQuadratureConfig& c);

// A requested GPIO line (RAII): open the chip, check the offset, request it.
class GpioLine {
 public:
  GpioLine() = default;
  GpioLine(const GpioLine&) = delete;
  GpioLine& operator=(const GpioLine&) = delete;
  ~GpioLine() { release(); }
  IoStatus request_output(const GpioLineConfig& c, const char* consumer, int initial);
  IoStatus request_edges(const std::string& chip, unsigned line, bool active_low, const char* consumer);
  void release();
  bool is_open() const { return line_ != nullptr; }
  gpiod_line* get() const { return line_; }

 private:
  IoStatus open_line(const std::string& chip, unsigned line);
  gpiod_chip* chip_ = nullptr;
  gpiod_line* line_ = nullptr;
};

// The reject output on one line. `active_low`: the electrical level that energises the output is
// low. Energise::to_pass holds the line energised between pulses; released (close(), or the
// process gone) it is de-energised, so wire the line's default level to de-energise.
class GpioRejectOutput final : public RejectOutput {
 public:
  GpioRejectOutput(GpioLineConfig config, Clock& clock, Energise energise = Energise::to_reject)
      : config_(std::move(config)), clock_(clock), levels_(levels_of(energise)) {}
  std::string name() const override;
  IoStatus open() override;  // line requested at its resting level
  void close() override;     // de-energised, released
  IoStatus pulse(TimeNs now, TimeNs length_ns) override;

 private:
  GpioLineConfig config_;
  Clock& clock_;
  OutputLevels levels_;
  GpioLine line_;
};

// Both lines' edges are read on a thread of its own, which also publishes a timestamped sample
// (stamped with the cell's clock) after each batch of edges and at least every sample period, so
// read_at() answers for a frame's exposure from the history.
class GpioQuadratureEncoder final : public BeltPosition {
 public:
  GpioQuadratureEncoder(GpioQuadratureConfig config, const Clock& clock)
      : config_(std::move(config)), clock_(clock), speed_(config_.speed_window_ns), history_(config_.history) {}
  ~GpioQuadratureEncoder() override { close(); }
  std::string name() const override;
  IoStatus open() override;
  void close() override;
  IoStatus read(TimeNs now, BeltSample& out) override { return read_at(now, out); }
  IoStatus read_at(TimeNs t, BeltSample& out) override;
  std::uint64_t decode_errors() const;

 private:
  void run();
  void publish_sample();  // the edge thread's
  GpioQuadratureConfig config_;
  const Clock& clock_;
  GpioLine a_, b_;
  mutable std::mutex mutex_;
  QuadratureDecoder decoder_;
  SpeedEstimator speed_;
  BeltHistory history_;
  std::atomic<bool> running_{false};
  std::thread thread_;
};

// Active edges of one input line (e.g. the reject confirmation sensor), stamped with the clock.
class GpioEdgeInput final : public ConfirmInput {
 public:
  GpioEdgeInput(GpioLineConfig config, const Clock& clock) : config_(std::move(config)), clock_(clock) {}
  ~GpioEdgeInput() override { close(); }
  std::string name() const override;
  IoStatus open() override;
  void close() override;
  IoStatus poll(TimeNs now, std::vector<TimeNs>& edges) override;
  std::vector<TimeNs> take_edges();

 private:
  void run();
  GpioLineConfig config_;
  const Clock& clock_;
  GpioLine line_;
  std::mutex mutex_;
  std::vector<TimeNs> edges_;
  std::atomic<bool> running_{false};
  std::thread thread_;
};

}  // namespace plc_io
