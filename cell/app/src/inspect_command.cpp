// `cell inspect IMAGE --recipe NAME`: every part in one image, located, verified and judged by a
// recipe, printed and optionally drawn.
#include <iostream>
#include <memory>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "cell/app/commands.hpp"
#include "cell/line/inspector.hpp"
#include "recipes/library.hpp"
#include "safe_input/image.hpp"

namespace cell::app {

// The line, as the commands and the composition root speak of it.
using namespace cell::line;
namespace {

struct InspectOptions {
  std::string image;
  std::string recipe;
  std::string library = "recipes/products";
  std::string method;
  std::string out;
  double px_per_mm = 0.0;
  int max_parts = 0;
  bool json = false;
};

void draw(cv::Mat& vis, const Inspection& in) {
  const cv::Scalar colour = in.verdict.accept ? cv::Scalar(0, 200, 0) : cv::Scalar(0, 0, 255);
  cv::rectangle(vis, cv::Rect(in.outline_px), colour, 1);
  cv::drawMarker(vis, in.center_px, colour, cv::MARKER_CROSS, 8);
  for (const auto& d : in.defects) cv::rectangle(vis, d.box_px, cv::Scalar(0, 0, 255), 1);
  const std::string label = in.verdict.accept ? fmt::format("ok {:.3f}", in.score)
                                              : fmt::format("{} {:.3f}", to_string(in.verdict.reason), in.score);
  cv::putText(vis, label, cv::Point(static_cast<int>(in.outline_px.x), std::max(10, static_cast<int>(in.outline_px.y) - 3)),
              cv::FONT_HERSHEY_SIMPLEX, 0.4, colour, 1);
}

void inspect_image(const InspectOptions& o) {
  const auto image = safe_input::read_gray_image(o.image);
  if (!image) throw CLI::ValidationError("IMAGE", o.image + ": " + image.error());
  auto loaded = recipes::RecipeLibrary(o.library).load_by_name(o.recipe);
  if (!loaded) throw CLI::ValidationError("--recipe", loaded.error().message());
  recipes::Recipe r = std::move(loaded).value();
  if (o.method == "l1") r.method = recipes::MatchMethod::l1;
  if (o.method == "l2") r.method = recipes::MatchMethod::l2;
  if (o.method == "ncc") r.method = recipes::MatchMethod::ncc;
  calibration::BeltFrame frame;
  frame.px_per_mm = o.px_per_mm > 0 ? o.px_per_mm : r.template_px_per_mm;
  frame.axis_x_px = image.value().cols / 2.0;
  frame.axis_y_px = image.value().rows / 2.0;
  Inspector inspector(r, frame);
  const auto found = inspector.inspect_all(image.value(), o.max_parts > 0 ? o.max_parts : r.max_parts_in_view);
  nlohmann::json all = nlohmann::json::array();
  if (!o.json) {
    std::cout << fmt::format("{} parts in {} by recipe {} ({}):\n", found.size(), o.image, r.name, recipes::to_string(r.method));
    std::cout << fmt::format("{:>3} {:>8} {:>8} {:>8} {:>8} {:>8} {:>7} {:>12} {:>8} {:>8} {:<14}\n", "#", "x px", "y px", "x mm",
                             "y mm", "angle", "score", "size mm", "defects", "def mm2", "verdict");
  }
  for (std::size_t i = 0; i < found.size(); ++i) {
    const Inspection& in = found[i];
    const auto mm = calibration::to_belt_mm(frame, in.center_px.x, in.center_px.y);
    double area = 0;
    for (const auto& d : in.defects) area += d.area_mm2;
    const std::string verdict = in.verdict.accept ? "accept" : std::string("reject ") + to_string(in.verdict.reason);
    if (o.json) {
      nlohmann::json boxes = nlohmann::json::array();
      for (const auto& d : in.defects) boxes.push_back({{"x", d.box_px.x}, {"y", d.box_px.y}, {"w", d.box_px.width}, {"h", d.box_px.height}, {"area_mm2", d.area_mm2}});
      all.push_back({{"x_px", in.center_px.x}, {"y_px", in.center_px.y}, {"x_mm", mm.x_mm}, {"y_mm", mm.y_mm},
                     {"angle_deg", in.angle_deg}, {"score", in.score}, {"size_along_mm", in.size_along_mm},
                     {"size_across_mm", in.size_across_mm}, {"defects", boxes}, {"verdict", in.verdict.accept ? "accept" : "reject"},
                     {"reason", to_string(in.verdict.reason)}});
    } else {
      std::cout << fmt::format("{:>3} {:>8.2f} {:>8.2f} {:>8.2f} {:>8.2f} {:>8.2f} {:>7.3f} {:>5.1f}x{:<6.1f} {:>8} {:>8.2f} {:<14}\n", i + 1,
                               in.center_px.x, in.center_px.y, mm.x_mm, mm.y_mm, in.angle_deg, in.score, in.size_along_mm,
                               in.size_across_mm, in.defects.size(), area, verdict);
      for (const auto& d : in.defects) {
        std::cout << fmt::format("      defect box {},{} {}x{} px, {:.2f} mm2\n", d.box_px.x, d.box_px.y, d.box_px.width, d.box_px.height, d.area_mm2);
      }
    }
  }
  if (o.json) std::cout << all.dump(2) << '\n';
  if (!o.out.empty()) {
    cv::Mat vis;
    cv::cvtColor(image.value(), vis, cv::COLOR_GRAY2BGR);
    for (const auto& in : found) draw(vis, in);
    if (!cv::imwrite(o.out, vis)) throw CLI::ValidationError("--out", "cannot write " + o.out);
  }
}

}  // namespace

void add_inspect_command(CLI::App& cli) {
  auto o = std::make_shared<InspectOptions>();
  auto* c = cli.add_subcommand("inspect", "locate, verify and judge every part in one image by a recipe");
  c->add_option("IMAGE", o->image, "grayscale image (PNG, PGM or JPEG)")->required();
  c->add_option("--recipe", o->recipe, "recipe name in the library")->required();
  c->add_option("--library", o->library, "recipe library folder")->capture_default_str();
  c->add_option("--method", o->method, "override the recipe's score: l1, l2 or ncc")->check(CLI::IsMember({"l1", "l2", "ncc"}));
  c->add_option("--px-per-mm", o->px_per_mm, "image scale (default: the recipe's)");
  c->add_option("--max", o->max_parts, "most parts to report (default: the recipe's max_parts_in_view)");
  c->add_option("--out", o->out, "write the image annotated with every match to this PNG");
  c->add_flag("--json", o->json, "print the matches as JSON");
  c->callback([o] { inspect_image(*o); });
}

}  // namespace cell::app
