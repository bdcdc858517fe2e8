#include "cell/app/head_recording.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "plc_io/log.hpp"

namespace cell::app {
namespace {

constexpr const char* kHeader =
    "time_s,frame,travel_mm,pan_deg,tilt_deg,state,seq,error_x_px,error_y_px,inside,follow_dt_s,tolerance_x_px,"
    "tolerance_y_px";
constexpr int kColumns = 13;

std::string opt(const std::optional<double>& v) { return v ? fmt::format("{:.3f}", *v) : std::string(); }

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream ss(line);
  std::string cell;
  while (std::getline(ss, cell, ',')) out.push_back(cell);
  if (!line.empty() && line.back() == ',') out.emplace_back();
  return out;
}

double number(const std::string& s, const std::string& where, const char* column) {
  std::size_t used = 0;
  double v = 0.0;
  try {
    v = std::stod(s, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != s.size() || s.empty() || !std::isfinite(v))
    throw std::runtime_error(where + ": column " + column + ": expected a number, got '" + s + "'");
  return v;
}

HeadTraceRow parse_row(const std::string& line, const std::string& where) {
  const std::vector<std::string> c = split(line);
  if (static_cast<int>(c.size()) != kColumns)
    throw std::runtime_error(where + ": expected " + std::to_string(kColumns) + " columns, got " + std::to_string(c.size()));
  HeadTraceRow r;
  r.time_s = number(c[0], where, "time_s");
  r.frame = static_cast<std::uint64_t>(number(c[1], where, "frame"));
  r.travel_mm = number(c[2], where, "travel_mm");
  r.pan_deg = number(c[3], where, "pan_deg");
  r.tilt_deg = number(c[4], where, "tilt_deg");
  r.state = c[5];
  if (!c[6].empty()) r.seq = static_cast<std::uint64_t>(number(c[6], where, "seq"));
  if (c[7].empty() != c[8].empty()) throw std::runtime_error(where + ": error_x_px and error_y_px: both or neither");
  if (!c[7].empty()) {
    r.error_x_px = number(c[7], where, "error_x_px");
    r.error_y_px = number(c[8], where, "error_y_px");
  }
  if (c[9] != "0" && c[9] != "1") throw std::runtime_error(where + ": column inside: expected 0 or 1, got '" + c[9] + "'");
  r.inside = c[9] == "1";
  r.follow_dt_s = number(c[10], where, "follow_dt_s");
  r.tolerance_x_px = number(c[11], where, "tolerance_x_px");
  r.tolerance_y_px = number(c[12], where, "tolerance_y_px");
  return r;
}

}  // namespace

HeadTraceFigures figures_of(const std::vector<HeadTraceRow>& rows) {
  HeadTraceFigures f;
  double sum_sq = 0.0;
  for (const HeadTraceRow& r : rows) {
    f.follow_s += r.follow_dt_s;
    if (r.inside) f.inside_s += r.follow_dt_s;
    if (!r.error_x_px) continue;
    const double e = std::hypot(*r.error_x_px, *r.error_y_px);
    sum_sq += e * e;
    f.error_max_px = std::max(f.error_max_px, e);
    ++f.error_frames;
  }
  if (f.error_frames > 0) f.error_rms_px = std::sqrt(sum_sq / static_cast<double>(f.error_frames));
  return f;
}

HeadRecording::HeadRecording(const std::filesystem::path& folder, const tracking::AimConfig& aim, sim::Line* line,
                             sim::SimPanTiltHead* head, double rate_hz, camera::RecordingFormat format)
    : folder_(folder),
      title_(fmt::format("pan/tilt head ({}, {}): tracking error of the followed parts", tracking::to_string(aim.law),
                         tracking::to_string(aim.arrangement))),
      tolerance_x_px_(aim.tolerance_fraction * aim.image_width_px / 2.0),
      tolerance_y_px_(aim.tolerance_fraction * aim.image_height_px / 2.0),
      line_(line),
      head_(head) {
  std::filesystem::create_directories(folder_);
  const std::filesystem::path csv = folder_ / kHeadTraceFile;
  csv_.open(csv);
  if (!csv_) throw std::runtime_error(csv.string() + ": cannot write the head's trace");
  csv_ << kHeader << "\n";
  if (line_ == nullptr || head_ == nullptr) return;
  camera::FrameRecorderConfig rc;
  rc.folder = (folder_ / kHeadFramesFolder).string();
  rc.nominal_rate_hz = rate_hz > 0 ? rate_hz : 30.0;
  rc.format = format;
  rc.wait_when_full = true;  // virtual time: every frame is kept
  frames_ = std::make_unique<camera::FrameRecorder>(rc);
}

HeadRecording::~HeadRecording() {
  try {
    close();
  } catch (const std::exception& e) {
    plc_io::logger("record")->error("{}", e.what());
  }
}

void HeadRecording::on_sample(const line::HeadSample& s) {
  if (closed_) return;
  const tracking::AimOutput& o = s.out;
  csv_ << fmt::format("{:.6f},{},{:.3f},{:.4f},{:.4f},{},{},{},{},{},{:.6f},{:.1f},{:.1f}\n", plc_io::s_from_ns(s.exposure),
                      s.frame, s.travel_mm, s.pose.pan_deg, s.pose.tilt_deg, tracking::to_string(o.state),
                      s.seq ? std::to_string(*s.seq) : std::string(), opt(o.error_x_px), opt(o.error_y_px),
                      o.inside_tolerance ? 1 : 0, s.follow_dt_s, tolerance_x_px_, tolerance_y_px_);
  if (!frames_) return;
  // The view from where the head really is at the exposure (the command is not sent yet).
  line_->render_view(s.exposure, head_->image_from_belt(s.exposure), view_);
  frames_->submit(camera::Frame{view_, s.exposure, s.frame}, s.travel_mm);
}

void HeadRecording::close() {
  if (closed_) return;
  closed_ = true;
  csv_.close();
  if (!csv_) throw std::runtime_error((folder_ / kHeadTraceFile).string() + ": the head's trace was not written whole");
  if (frames_) frames_->close();
  plot_head_trace(folder_ / kHeadTraceFile, folder_ / kHeadErrorPicture, title_);
}

std::vector<HeadTraceRow> read_head_trace(const std::filesystem::path& csv) {
  std::ifstream in(csv);
  if (!in) throw std::runtime_error(csv.string() + ": cannot read");
  std::string line;
  if (!std::getline(in, line) || line != kHeader)
    throw std::runtime_error(csv.string() + ":1: not a head trace (expected the header " + std::string(kHeader) + ")");
  std::vector<HeadTraceRow> rows;
  for (int n = 2; std::getline(in, line); ++n) rows.push_back(parse_row(line, csv.string() + ":" + std::to_string(n)));
  return rows;
}

namespace {

struct Panel {
  cv::Rect area;
  double t0, t1, half_range;
  cv::Point at(double t, double e) const {
    const double fx = (t - t0) / std::max(t1 - t0, 1e-9);
    const double fy = 0.5 - 0.5 * std::clamp(e / half_range, -1.0, 1.0);
    return {area.x + static_cast<int>(std::lround(fx * area.width)), area.y + static_cast<int>(std::lround(fy * area.height))};
  }
};

const cv::Scalar kInk(40, 40, 40), kGrid(215, 215, 215), kBand(205, 240, 205), kBound(40, 140, 40), kError(200, 60, 20),
    kOutside(20, 20, 220);

void label(cv::Mat& img, const std::string& text, cv::Point at, double scale = 0.45) {
  cv::putText(img, text, at, cv::FONT_HERSHEY_SIMPLEX, scale, kInk, 1, cv::LINE_AA);
}

void draw_panel(cv::Mat& img, const Panel& p, const std::vector<HeadTraceRow>& rows, bool x_axis, const std::string& name) {
  const double tol = x_axis ? rows.front().tolerance_x_px : rows.front().tolerance_y_px;
  cv::rectangle(img, cv::Point(p.area.x, p.at(0, tol).y), cv::Point(p.area.br().x, p.at(0, -tol).y), kBand, cv::FILLED);
  for (const double e : {-tol, tol}) cv::line(img, p.at(p.t0, e), p.at(p.t1, e), kBound, 1, cv::LINE_AA);
  cv::line(img, p.at(p.t0, 0), p.at(p.t1, 0), kGrid, 1);
  cv::rectangle(img, p.area, kInk, 1);
  // Points joined within a follow (the same part on consecutive frames), apart between follows.
  const HeadTraceRow* prev = nullptr;
  for (const HeadTraceRow& r : rows) {
    if (!r.error_x_px) {
      prev = nullptr;
      continue;
    }
    const double e = x_axis ? *r.error_x_px : *r.error_y_px;
    const cv::Point q = p.at(r.time_s, e);
    if (prev != nullptr && prev->seq == r.seq && r.frame == prev->frame + 1)
      cv::line(img, p.at(prev->time_s, x_axis ? *prev->error_x_px : *prev->error_y_px), q, kError, 1, cv::LINE_AA);
    cv::circle(img, q, 2, r.inside ? kError : kOutside, cv::FILLED, cv::LINE_AA);
    prev = &r;
  }
  label(img, name, cv::Point(p.area.x + 6, p.area.y + 16));
  label(img, fmt::format("+{:.0f}", p.half_range), cv::Point(4, p.area.y + 12));
  label(img, fmt::format("-{:.0f}", p.half_range), cv::Point(4, p.area.br().y));
  label(img, fmt::format("+-{:.0f}: tolerance area", tol), cv::Point(p.area.br().x - 190, p.at(0, tol).y - 4), 0.4);
}

}  // namespace

cv::Mat draw_head_error(const std::vector<HeadTraceRow>& rows, const std::string& title) {
  cv::Mat img(620, 1000, CV_8UC3, cv::Scalar(255, 255, 255));
  const HeadTraceFigures f = figures_of(rows);
  label(img, title, cv::Point(10, 22), 0.55);
  if (rows.empty() || f.error_frames == 0) {
    label(img, "no follow in this run", cv::Point(10, 60));
    return img;
  }
  label(img, fmt::format("error from the image centre: rms {:.1f} px, max {:.1f} px; inside the tolerance area {:.1f} % of "
                         "{:.2f} s following (red: outside the area, either axis)",
                         f.error_rms_px, f.error_max_px, 100.0 * f.inside_share(), f.follow_s),
        cv::Point(10, 44), 0.45);
  double t0 = 1e300, t1 = -1e300, range = 0.0;
  for (const HeadTraceRow& r : rows) {
    if (!r.error_x_px) continue;
    t0 = std::min(t0, r.time_s), t1 = std::max(t1, r.time_s);
    range = std::max({range, std::abs(*r.error_x_px), std::abs(*r.error_y_px)});
  }
  range = std::max(range, 1.5 * std::max(rows.front().tolerance_x_px, rows.front().tolerance_y_px));
  const Panel px{cv::Rect(50, 60, 930, 240), t0, t1, range};
  const Panel py{cv::Rect(50, 330, 930, 240), t0, t1, range};
  draw_panel(img, px, rows, true, "error x (px)");
  draw_panel(img, py, rows, false, "error y (px)");
  for (int i = 0; i <= 10; ++i) {
    const double t = t0 + (t1 - t0) * i / 10.0;
    const cv::Point q = py.at(t, -range);
    cv::line(img, q, q + cv::Point(0, 5), kInk, 1);
    label(img, fmt::format("{:.1f}", t), q + cv::Point(-12, 20), 0.4);
  }
  label(img, "time (s)", cv::Point(470, 612), 0.45);
  return img;
}

void plot_head_trace(const std::filesystem::path& csv, const std::filesystem::path& png, std::string title) {
  const std::vector<HeadTraceRow> rows = read_head_trace(csv);
  if (title.empty()) title = "pan/tilt head: tracking error, " + csv.string();
  const cv::Mat img = draw_head_error(rows, title);
  if (!cv::imwrite(png.string(), img)) throw std::runtime_error(png.string() + ": cannot write the picture");
}

}  // namespace cell::app
