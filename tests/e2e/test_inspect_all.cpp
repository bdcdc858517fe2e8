// cell inspect's core: every part in one frame located, verified and judged by the shipped recipe.
#include <doctest/doctest.h>

#include <cmath>
#include <optional>

#include "cell/line/inspector.hpp"
#include "cell/sim/render.hpp"
#include "recipes/library.hpp"

TEST_CASE("inspect_all finds each gear once and rejects the notched one with its defect box over the notch") {
  auto loaded = recipes::RecipeLibrary(CELL_SOURCE_DIR "/recipes/products").load_by_name("gear20");
  REQUIRE_MESSAGE(loaded.has_value(), loaded.error().message());
  calibration::BeltFrame frame;
  cell::line::Inspector inspector(loaded.value(), frame);

  using cell::sim::Defect;
  const double ppm = 3.0;
  cell::sim::BeltTexture belt(9, ppm, 480);
  const std::vector<std::pair<Defect, cv::Point2d>> parts{
      {Defect::none, {150.3, 200.6}}, {Defect::gear_notch, {330.0, 260.2}}, {Defect::none, {500.7, 150.1}}};
  std::vector<cell::sim::Sprite> sprites;
  for (std::size_t i = 0; i < parts.size(); ++i) {
    cell::sim::PartLook look;
    look.product = cell::sim::Product::gear;
    look.defect = parts[i].first;
    look.angle_deg = 37.0 * static_cast<double>(i) - 50.0;
    look.seed = 100 + i;
    sprites.push_back(cell::sim::render_part(look, ppm));
  }
  std::vector<cell::sim::PlacedSprite> placed;
  for (std::size_t i = 0; i < parts.size(); ++i) placed.push_back({&sprites[i], parts[i].second});
  cv::Mat image(480, 640, CV_8UC1);
  cell::sim::Optics optics;
  optics.gain = 0.8;
  cell::sim::compose_frame(belt, 0.0, placed, optics, image);

  const auto found = inspector.inspect_all(image, 6);
  REQUIRE(found.size() == 3);
  for (std::size_t i = 0; i < parts.size(); ++i) {
    const auto& [defect, centre] = parts[i];
    const auto it = std::find_if(found.begin(), found.end(), [&](const cell::line::Inspection& in) {
      return cv::norm(in.center_px - centre) < 1.5;
    });
    REQUIRE_MESSAGE(it != found.end(), "part ", i, " not found at its place");
    if (defect == Defect::none) {
      CHECK(it->verdict.accept);
      CHECK(it->defects.empty());
    } else {
      CHECK_FALSE(it->verdict.accept);
      REQUIRE_FALSE(it->defects.empty());
      // The notch's box, from the sprite into the frame.
      const cell::sim::Sprite& s = sprites[i];
      const cv::Rect notch(s.defect_box_px.x + static_cast<int>(centre.x - s.center_px.x),
                           s.defect_box_px.y + static_cast<int>(centre.y - s.center_px.y), s.defect_box_px.width,
                           s.defect_box_px.height);
      CHECK((it->defects.front().box_px & notch).area() > 0);
    }
  }
}

TEST_CASE("the leading edge is measured on belt when the blob stops short of a dark limb") {
  // Drawn here, not by the simulator: a bright part on a dark, noisy belt whose last 30 columns
  // downstream (a shaded limb) are darker than the belt, so a detector's blob may stop where the
  // bright face ends. The caliper window that starts from such a blob ends inside the limb; the
  // edge it finds there lies before columns that are still part, not belt.
  auto loaded = recipes::RecipeLibrary(CELL_SOURCE_DIR "/recipes/products").load_by_name("can330");
  REQUIRE_MESSAGE(loaded.has_value(), loaded.error().message());
  calibration::BeltFrame frame;
  cell::line::Inspector inspector(loaded.value(), frame);
  cv::Mat image(480, 640, CV_8UC1);
  cv::RNG rng(7);
  rng.fill(image, cv::RNG::NORMAL, 28, 2.5);
  const int face_x0 = 150, face_x1 = 330, limb_x1 = 360, y0 = 80, y1 = 400;  // limb: [face_x1, limb_x1)
  image(cv::Rect(face_x0, y0, face_x1 - face_x0, y1 - y0)).setTo(150);
  image(cv::Rect(face_x1, y0, limb_x1 - face_x1, y1 - y0)).setTo(10);
  const cv::Rect blob(face_x0, y0, face_x1 - face_x0, y1 - y0);  // the bright face only
  for (const bool unjudged_view : {false, true}) {
    CAPTURE(unjudged_view);
    const std::optional<double> lead =
        unjudged_view ? inspector.leading_edge_px(image, blob, {}) : inspector.inspect(image, blob, {}).lead_x_px;
    REQUIRE(lead.has_value());
    CHECK(std::abs(*lead - (limb_x1 - 1)) <= 1.0);  // the centre of the limb's last column
  }
}
