// Writes example frames of the simulated line as PNG files and times compose_frame.
//   render_demo OUT_DIR          frames and defect mosaics into OUT_DIR
//   render_demo --bench [N]      prints JSON timings (sprite rendering, compose_frame)
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "cell/sim/render.hpp"

using namespace cell::sim;

namespace {

constexpr double kPxPerMm = 3.0;

struct Scene {
  BeltTexture belt{7, kPxPerMm, 480};
  std::vector<Sprite> sprites;
  std::vector<PlacedSprite> placed;
};

// Three frames' worth of parts: between them every defect appears once.
void build_scene(Scene& sc, int which = 0) {
  const std::vector<std::vector<PartLook>> sets = {
      {{Product::can, Defect::none, 1.5, 11},
       {Product::can, Defect::can_dent, -2.0, 12},
       {Product::gear, Defect::none, 13.0, 21},
       {Product::gear, Defect::gear_notch, 40.0, 22},
       {Product::gear, Defect::gear_missing_tooth, 77.0, 23},
       {Product::gear, Defect::none, 5.0, 24}},
      {{Product::can, Defect::can_torn_label, 2.5, 13},
       {Product::can, Defect::can_wrong_label, -1.0, 14},
       {Product::gear, Defect::gear_crack, 3.0, 25},
       {Product::gear, Defect::gear_short_shot, 50.0, 26},
       {Product::gear, Defect::none, 91.0, 27},
       {Product::gear, Defect::none, 14.0, 28}},
      {{Product::can, Defect::can_missing_label, 0.5, 15},
       {Product::can, Defect::none, -2.8, 16},
       {Product::gear, Defect::none, 33.0, 29},
       {Product::gear, Defect::gear_notch, 140.0, 30},
       {Product::gear, Defect::gear_crack, 200.0, 31},
       {Product::gear, Defect::gear_short_shot, 270.0, 32}},
  };
  const cv::Point2d where[] = {{130.5, 235.25}, {345.3, 250.0}, {520.0, 90.0},
                               {545.2, 240.6},  {520.7, 395.1}, {630.0, 300.0}};
  sc.sprites.clear();
  sc.placed.clear();
  for (const auto& l : sets[static_cast<std::size_t>(which)])
    sc.sprites.push_back(render_part(l, kPxPerMm));
  for (std::size_t i = 0; i < sc.sprites.size(); ++i)
    sc.placed.push_back({&sc.sprites[i], where[i]});
}

cv::Mat mosaic(Product product, const std::vector<Defect>& defects, int zoom) {
  std::vector<cv::Mat> tiles;
  BeltTexture belt(3, kPxPerMm, 480);
  for (std::size_t i = 0; i < defects.size(); ++i) {
    const double k = static_cast<double>(i);
    const Sprite s = render_part(
        {product, defects[i], product == Product::gear ? 17.0 * k : 2.0, 100 + i}, kPxPerMm);
    cv::Mat frame(s.gray.rows + 20, s.gray.cols + 20, CV_8UC1);
    const PlacedSprite p{&s, s.center_px + cv::Point2d(10, 10)};
    compose_frame(belt, 50.0 * k, {p}, Optics{}, frame);
    cv::Mat big;
    cv::resize(frame, big, cv::Size(), zoom, zoom, cv::INTER_NEAREST);
    cv::cvtColor(big, big, cv::COLOR_GRAY2BGR);
    if (!s.defect_box_px.empty()) {
      const cv::Rect b((s.defect_box_px.x + 10) * zoom, (s.defect_box_px.y + 10) * zoom,
                       s.defect_box_px.width * zoom, s.defect_box_px.height * zoom);
      cv::rectangle(big, b, cv::Scalar(0, 0, 255), 1);
    }
    cv::putText(big, to_string(defects[i]), {4, 14}, cv::FONT_HERSHEY_SIMPLEX, 0.45, {0, 255, 255},
                1);
    tiles.push_back(big);
  }
  int h = 0;
  for (auto& t : tiles) h = std::max(h, t.rows);
  for (auto& t : tiles) cv::copyMakeBorder(t, t, 0, h - t.rows, 0, 4, cv::BORDER_CONSTANT);
  cv::Mat out;
  cv::hconcat(tiles, out);
  return out;
}

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// CPU time of the whole process (all threads), in ms: robust when the machine is shared.
double cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}

int bench(int n) {
  auto t0 = std::chrono::steady_clock::now();
  Scene sc;
  const double belt_ms = ms_since(t0);
  t0 = std::chrono::steady_clock::now();
  const Sprite gear = render_part({Product::gear, Defect::gear_notch, 33.0, 5}, kPxPerMm);
  const double gear_ms = ms_since(t0);
  t0 = std::chrono::steady_clock::now();
  const Sprite can = render_part({Product::can, Defect::can_torn_label, 2.0, 5}, kPxPerMm);
  const double can_ms = ms_since(t0);
  build_scene(sc);
  cv::Mat frame(480, 640, CV_8UC1);
  Optics optics;
  optics.motion_blur_px = 0.0;
  compose_frame(sc.belt, 0.0, sc.placed, optics, frame);  // warm-up (noise table)
  struct Timing {
    double wall_ms, cpu_ms;
  };
  const auto run = [&](double blur, const std::vector<PlacedSprite>& parts) {
    optics.motion_blur_px = blur;
    const auto s = std::chrono::steady_clock::now();
    const double c0 = cpu_ms();
    for (int i = 0; i < n; ++i) {
      optics.noise_seed = static_cast<std::uint64_t>(i);
      compose_frame(sc.belt, 0.37 * i, parts, optics, frame);
    }
    return Timing{ms_since(s) / n, (cpu_ms() - c0) / n};
  };
  const Timing empty = run(0.0, {});
  const Timing scene = run(0.0, sc.placed);
  const Timing blur = run(4.5, sc.placed);
  double c0 = cpu_ms();
  for (int i = 0; i < 5; ++i)
    render_part({Product::can, Defect::none, 1.0, static_cast<std::uint64_t>(i)}, kPxPerMm);
  const double can_cpu_ms = (cpu_ms() - c0) / 5;
  c0 = cpu_ms();
  for (int i = 0; i < 20; ++i)
    render_part({Product::gear, Defect::none, 1.0, static_cast<std::uint64_t>(i)}, kPxPerMm);
  const double gear_cpu_ms = (cpu_ms() - c0) / 20;
  std::printf(
      "{\"frame\": \"640x480\", \"px_per_mm\": %.1f, \"frames\": %d, \"belt_texture_build_ms\": "
      "%.1f,"
      " \"render_gear_sprite_ms\": %.2f, \"render_gear_sprite_cpu_ms\": %.2f,"
      " \"render_can_sprite_ms\": %.1f, \"render_can_sprite_cpu_ms\": %.1f,"
      " \"compose_belt_only_ms\": %.3f, \"compose_belt_only_cpu_ms\": %.3f,"
      " \"compose_2cans_4gears_ms\": %.3f, \"compose_2cans_4gears_cpu_ms\": %.3f,"
      " \"compose_2cans_4gears_blur4.5_ms\": %.3f, \"compose_2cans_4gears_blur4.5_cpu_ms\": "
      "%.3f}\n",
      kPxPerMm, n, belt_ms, gear_ms, gear_cpu_ms, can_ms, can_cpu_ms, empty.wall_ms, empty.cpu_ms,
      scene.wall_ms, scene.cpu_ms, blur.wall_ms, blur.cpu_ms);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc >= 2 && std::string(argv[1]) == "--bench")
    return bench(argc >= 3 ? std::atoi(argv[2]) : 500);
  if (argc < 2) {
    std::fprintf(stderr, "usage: render_demo OUT_DIR | --bench [N]\n");
    return 2;
  }
  const std::string dir = argv[1];
  Scene sc;
  cv::Mat frame(480, 640, CV_8UC1);
  const double gains[] = {1.1, 0.75, 1.25};
  for (int i = 0; i < 3; ++i) {
    build_scene(sc, i);
    Optics optics;
    optics.gain = gains[i];
    optics.noise_sigma = 2.0;
    optics.motion_blur_px = 1.5 * i;
    optics.noise_seed = static_cast<std::uint64_t>(i);
    compose_frame(sc.belt, 123.4 + 700.0 * i, sc.placed, optics, frame);
    cv::imwrite(dir + "/sim_frame_" + std::to_string(i + 1) + ".png", frame);
  }
  cv::imwrite(dir + "/sim_gears.png",
              mosaic(Product::gear,
                     {Defect::none, Defect::gear_missing_tooth, Defect::gear_notch,
                      Defect::gear_crack, Defect::gear_short_shot},
                     4));
  cv::imwrite(dir + "/sim_cans.png", mosaic(Product::can,
                                            {Defect::none, Defect::can_dent, Defect::can_torn_label,
                                             Defect::can_missing_label, Defect::can_wrong_label},
                                            1));
  std::printf("wrote %s/sim_frame_{1,2,3}.png, sim_gears.png, sim_cans.png\n", dir.c_str());
  return 0;
}
