#include "cell/services/metrics.hpp"

#include <fmt/format.h>

namespace cell::services {
namespace {

class Exposition {
 public:
  void family(const char* name, const char* type, const char* help) {
    out_ += fmt::format("# HELP {} {}\n# TYPE {} {}\n", name, help, name, type);
  }
  void sample(const std::string& name, double value, const std::string& labels = "") {
    out_ += name + (labels.empty() ? "" : "{" + labels + "}") + " " + number(value) + "\n";
  }
  void single(const char* name, const char* type, const char* help, double value) {
    family(name, type, help);
    sample(name, value);
  }
  // Buckets are kept in ms; the exposition is in seconds, as Prometheus names want.
  void histogram(const char* name, const char* help, const Histogram& h) {
    family(name, "histogram", help);
    std::uint64_t cumulative = 0;
    for (std::size_t i = 0; i < h.upper_bounds.size(); ++i) {
      cumulative += h.counts[i];
      sample(std::string(name) + "_bucket", static_cast<double>(cumulative), "le=\"" + number(h.upper_bounds[i] / 1000.0) + "\"");
    }
    sample(std::string(name) + "_bucket", static_cast<double>(h.count), "le=\"+Inf\"");
    sample(std::string(name) + "_sum", h.sum / 1000.0);
    sample(std::string(name) + "_count", static_cast<double>(h.count));
  }
  std::string take() { return std::move(out_); }

 private:
  static std::string number(double v) { return fmt::format("{}", v); }
  std::string out_;
};

// Label values escape backslash, quote and newline (the format's only escapes).
std::string escaped(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '\\' || c == '"') out += '\\';
    if (c == '\n') {
      out += "\\n";
      continue;
    }
    out += c;
  }
  return out;
}

// A fault's labels: its stable name and its number in the PLC's fault table.
std::string fault_labels(const FaultText& t) {
  return fmt::format("fault=\"{}\",code=\"{}\"", t.name, static_cast<int>(t.code));
}

void counters(Exposition& x, const line::Counters& c) {
  const auto u = [](std::uint64_t v) { return static_cast<double>(v); };
  x.single("cell_frames_total", "counter", "Frames processed.", u(c.frames));
  x.single("cell_camera_faults_total", "counter", "Grabs that failed.", u(c.camera_faults));
  x.single("cell_frames_dropped_total", "counter", "Frames never processed.", u(c.frames_dropped));
  x.single("cell_frames_late_total", "counter", "Frames processed later than the bound after their exposure.", u(c.frames_late));
  x.single("cell_parts_total", "counter", "Verdicts given.", u(c.parts));
  x.single("cell_accepted_total", "counter", "Parts accepted.", u(c.accepted));
  x.family("cell_rejected_total", "counter", "Parts rejected, by reason.");
  for (std::size_t i = 1; i < line::kReasonCount; ++i)
    x.sample("cell_rejected_total", u(c.rejected_by_reason[i]),
             fmt::format("reason=\"{}\"", line::to_string(static_cast<line::Reason>(i))));
  x.single("cell_rejects_fired_total", "counter", "Pulses sent to the reject arm.", u(c.rejects_fired));
  x.single("cell_rejects_confirmed_total", "counter", "Pulses the confirmation sensor saw.", u(c.rejects_confirmed));
  x.single("cell_rejects_unconfirmed_total", "counter", "Pulses not confirmed within the window.", u(c.rejects_unconfirmed));
  x.single("cell_reject_output_faults_total", "counter", "Pulses the reject output refused.", u(c.reject_output_faults));
  x.single("cell_rejects_too_late_total", "counter", "Rejects whose strike point had passed.", u(c.rejects_too_late));
  x.single("cell_timing_faults_total", "counter", "Times the cell entered its safe state for a timing fault.", u(c.timing_faults));
  x.single("cell_recipe_switches_total", "counter", "Recipe switches.", u(c.recipe_switches));
}

}  // namespace

std::string prometheus_text(const LiveStatus* s, const std::optional<PublisherState>& mqtt) {
  Exposition x;
  const LiveStatus none;
  const LiveStatus& st = s != nullptr ? *s : none;
  x.family("cell_info", "gauge", "The cell and its active recipe.");
  x.sample("cell_info", 1, fmt::format("cell=\"{}\",recipe=\"{}\"", escaped(st.cell), escaped(st.recipe)));
  x.single("cell_running", "gauge", "1 while the cell judges parts.", st.running ? 1 : 0);
  counters(x, st.counters);
  const double parts = static_cast<double>(st.counters.parts);
  x.single("cell_reject_ratio", "gauge", "Rejected over judged parts since the counters were reset.",
           parts > 0 ? static_cast<double>(st.counters.rejected) / parts : 0.0);
  x.single("cell_frame_rate_hz", "gauge", "Frames processed per second, lately.", st.frame_rate_hz);
  x.single("cell_belt_speed_mm_per_second", "gauge", "The belt speed the cell works with.", st.belt_speed_mm_s);
  x.histogram("cell_inspection_seconds", "Detect-to-verdict time of each judged part.", st.inspection_ms);
  x.histogram("cell_reject_lateness_seconds", "Each reject pulse's call after its due instant.", st.reject_lateness_ms);
  x.single("cell_safe_state", "gauge", "1 while every part is rejected (a timing fault or the PLC's watchdog).",
           st.safe_state ? 1 : 0);
  x.family("cell_fault_active", "gauge", "1 while the fault is active.");
  for (const FaultText& t : fault_texts())
    x.sample("cell_fault_active", st.fault_table.is_active(t.code) ? 1 : 0, fault_labels(t));
  x.family("cell_fault_occurrences_total", "counter",
           "Occurrences of each fault code, as the PLC's fault block counts them (count_fault_N).");
  for (const FaultText& t : fault_texts())
    x.sample("cell_fault_occurrences_total", st.fault_table.occurrences(t.code), fault_labels(t));
  x.single("cell_head_state", "gauge",
           "The pan/tilt head as input 82 shows it: 0 no head, 1 idle, 2 following, 3 returning, 4 fault.",
           static_cast<double>(st.head.state));
  x.single("cell_camera_up", "gauge", "1 while frames are coming.", st.camera_ok ? 1 : 0);
  x.single("cell_plc_link_configured", "gauge", "1 when the cell serves a PLC.", st.plc ? 1 : 0);
  if (st.plc) {
    x.single("cell_plc_online", "gauge", "1 while the PLC holds the cell online.", st.plc->online ? 1 : 0);
    x.single("cell_plc_watchdog_expired", "gauge", "1 while the PLC's heartbeat has stopped.", st.plc->watchdog_expired ? 1 : 0);
    x.single("cell_plc_connections", "gauge", "Open Modbus TCP connections.", static_cast<double>(st.plc->connections));
  }
  if (mqtt) {
    x.single("cell_mqtt_connected", "gauge", "1 while connected to the MQTT broker.", mqtt->connected ? 1 : 0);
    x.single("cell_mqtt_queued", "gauge", "Messages waiting for the broker's acknowledgement.", static_cast<double>(mqtt->queued));
    x.single("cell_mqtt_published_total", "counter", "Messages the broker acknowledged.", static_cast<double>(mqtt->published));
  }
  return x.take();
}

}  // namespace cell::services
