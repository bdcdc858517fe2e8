// `cell teach`: build a recipe from sample images of good (and bad) parts on the belt.
// `cell samples`: write sample images of simulated parts (what the shipped recipes were taught on).
#include <CLI/CLI.hpp>

#include <algorithm>
#include <iostream>
#include <memory>
#include <random>
#include <sstream>

#include <opencv2/imgcodecs.hpp>

#include "calibration/calibration.hpp"
#include "cell/app/commands.hpp"
#include "cell/app/teach.hpp"
#include "cell/sim/render.hpp"
#include "safe_input/image.hpp"

namespace cell::app {

// The line, as the commands and the composition root speak of it.
using namespace cell::line;
namespace {

namespace fs = std::filesystem;

struct TeachCli {
  std::string good, bad, name, roi, method = "ncc", library = "recipes/products", calibration, source;
  int number = 0;
  double px_per_mm = 3.0, min_defect_area_mm2 = 1.0, angle_range_deg = 0.0;
  bool dry_run = false;
};

[[noreturn]] void fail(const std::string& why) {
  std::cerr << "cell teach: " << why << "\n";
  throw CLI::RuntimeError(1);
}

std::vector<TeachSample> read_samples(const std::string& dir) {
  std::vector<fs::path> files;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    std::string ext = e.path().extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
    if (ext == ".png" || ext == ".pgm" || ext == ".jpg" || ext == ".jpeg") files.push_back(e.path());
  }
  if (ec) fail("cannot read the folder " + dir + ": " + ec.message());
  std::sort(files.begin(), files.end());
  std::vector<TeachSample> out;
  for (const auto& f : files) {
    auto img = safe_input::read_gray_image(f);
    if (!img) fail(f.string() + ": expected " + img.error());
    out.push_back({f.filename().string(), img.value()});
  }
  return out;
}

cv::Rect parse_roi(const std::string& s) {
  int v[4];
  char c1, c2, c3;
  std::istringstream in(s);
  if (!(in >> v[0] >> c1 >> v[1] >> c2 >> v[2] >> c3 >> v[3]) || c1 != ',' || c2 != ',' || c3 != ',' ||
      v[2] <= 0 || v[3] <= 0 || v[0] < 0 || v[1] < 0)
    fail("--roi: expected x,y,w,h in pixels, got '" + s + "'");
  return {v[0], v[1], v[2], v[3]};
}

std::string command_line(const TeachCli& o) {
  std::ostringstream c;
  c << "cell teach --good " << o.good;
  if (!o.bad.empty()) c << " --bad " << o.bad;
  c << " --name " << o.name << " --number " << o.number;
  if (!o.roi.empty()) c << " --roi " << o.roi;
  if (!o.calibration.empty()) c << " --calibration " << o.calibration;
  else c << " --px-per-mm " << o.px_per_mm;
  if (o.method != "ncc") c << " --method " << o.method;
  if (o.min_defect_area_mm2 != 1.0) c << " --min-defect-area-mm2 " << o.min_defect_area_mm2;
  if (o.angle_range_deg > 0) c << " --angle-range " << o.angle_range_deg;
  c << " --library " << o.library;
  return c.str();
}

void run_teach(const TeachCli& o) {
  TeachOptions t;
  t.name = o.name;
  t.number = o.number;
  t.px_per_mm = o.px_per_mm;
  t.min_defect_area_mm2 = o.min_defect_area_mm2;
  t.method = o.method == "l1" ? recipes::MatchMethod::l1 : o.method == "l2" ? recipes::MatchMethod::l2
                                                                             : recipes::MatchMethod::ncc;
  if (o.angle_range_deg > 0) t.angle_range_deg = o.angle_range_deg;
  if (!o.roi.empty()) t.roi = parse_roi(o.roi);
  if (!o.calibration.empty()) {
    auto cal = calibration::load_calibration(o.calibration);
    if (!cal) fail(cal.error().message());
    if (!cal->belt_frame.present) fail(o.calibration + ": expected a belt_frame section (cell calibrate scale)");
    t.px_per_mm = cal->belt_frame.frame.px_per_mm;
  }
  const auto good = read_samples(o.good);
  const auto bad = o.bad.empty() ? std::vector<TeachSample>{} : read_samples(o.bad);
  const TeachResult r = teach_recipe(good, bad, t);
  std::cout << r.summary;
  if (!r.recipe) fail("expected " + r.error);
  const std::string cmd = command_line(o);
  std::ostringstream readme;
  readme << "# " << o.name << " (product number " << o.number << ")\n\n"
         << "Taught with:\n\n    " << cmd << "\n\n"
         << "from " << good.size() << " good and " << bad.size() << " bad sample images"
         << (o.source.empty() ? std::string(".") : ", made with:\n\n    " + o.source) << "\n\n"
         << "```\n" << r.summary << "```\n";
  if (o.dry_run) {
    std::cout << "dry run: not written\n";
    return;
  }
  const fs::path folder = fs::path(o.library) / o.name;
  const std::string err = write_recipe_folder(*r.recipe, folder, readme.str());
  if (!err.empty()) fail(err);
  std::cout << "written: " << folder.string() << "\n";
}

struct SamplesCli {
  std::string product = "gear", out;
  int good = 8, bad = 4;
  double px_per_mm = 3.0;
  std::uint64_t seed = 1;
};

// One part on the belt per image, as the simulated line's camera sees it: random pose, belt
// position, lighting gain and noise.
void run_samples(const SamplesCli& o) {
  const sim::Product product = o.product == "can" ? sim::Product::can : sim::Product::gear;
  std::vector<sim::Defect> defects;
  for (int d = 1; d <= static_cast<int>(sim::Defect::can_wrong_label); ++d)
    if (sim::defect_applies(product, static_cast<sim::Defect>(d))) defects.push_back(static_cast<sim::Defect>(d));
  std::mt19937_64 rng(o.seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const int w = 640, h = 480;
  sim::BeltTexture belt(o.seed, o.px_per_mm, h);
  for (const char* kind : {"good", "bad"}) {
    const bool is_good = std::string(kind) == "good";
    fs::create_directories(fs::path(o.out) / kind);
    for (int i = 0; i < (is_good ? o.good : o.bad); ++i) {
      sim::PartLook look;
      look.product = product;
      look.seed = rng();
      look.angle_deg = product == sim::Product::gear ? unit(rng) * 360.0 - 180.0 : (unit(rng) * 2.0 - 1.0) * 3.0;
      look.defect = is_good ? sim::Defect::none : defects[static_cast<std::size_t>(i) % defects.size()];
      const sim::Sprite s = sim::render_part(look, o.px_per_mm);
      sim::Optics optics;
      optics.gain = 0.7 + 0.6 * unit(rng);
      optics.noise_seed = rng();
      const cv::Point2d at(w / 2.0 + (unit(rng) - 0.5) * 60.0, h / 2.0 + (unit(rng) - 0.5) * 40.0);
      cv::Mat frame(h, w, CV_8UC1);
      sim::compose_frame(belt, unit(rng) * 4000.0, {{&s, at}}, optics, frame);
      char name[64];
      std::snprintf(name, sizeof name, "%02d-%s.png", i, is_good ? "good" : sim::to_string(look.defect));
      if (!cv::imwrite((fs::path(o.out) / kind / name).string(), frame)) fail("cannot write into " + o.out);
    }
  }
  std::cout << "written: " << o.good << " good and " << o.bad << " bad " << o.product << " images in " << o.out << "\n";
}

}  // namespace

void add_teach_command(CLI::App& cli) {
  auto o = std::make_shared<TeachCli>();
  auto* t = cli.add_subcommand("teach", "build a recipe from sample images of good (and bad) parts");
  t->add_option("--good", o->good, "folder of images of good parts, one part per image")->required();
  t->add_option("--bad", o->bad, "folder of images of bad parts: the recipe must reject each");
  t->add_option("--name", o->name, "product name (the recipe folder's name)")->required();
  t->add_option("--number", o->number, "product number the PLC selects")->required()->check(CLI::Range(1, 65535));
  t->add_option("--roi", o->roi, "x,y,w,h: where the part lies in every image (default: whole image)");
  t->add_option("--px-per-mm", o->px_per_mm, "camera scale on the belt")->capture_default_str();
  t->add_option("--calibration", o->calibration, "take px/mm from this calibration file instead");
  t->add_option("--method", o->method, "l1, l2 or ncc")->check(CLI::IsMember({"l1", "l2", "ncc"}))->capture_default_str();
  t->add_option("--min-defect-area-mm2", o->min_defect_area_mm2, "smallest defect that rejects")->capture_default_str();
  t->add_option("--angle-range", o->angle_range_deg, "rotation search +-deg (default: learned from the samples)");
  t->add_option("--library", o->library, "recipe library to write NAME/ into")->capture_default_str();
  t->add_flag("--dry-run", o->dry_run, "teach and report, write nothing");
  t->add_option("--source", o->source, "how the sample images were made (recorded in README.md)");
  t->callback([o] { run_teach(*o); });

  auto so = std::make_shared<SamplesCli>();
  auto* s = cli.add_subcommand("samples", "write sample images of simulated parts on the belt (for teach)");
  s->add_option("--product", so->product, "gear or can")->check(CLI::IsMember({"gear", "can"}))->capture_default_str();
  s->add_option("--good", so->good, "number of good parts")->check(CLI::Range(0, 1000))->capture_default_str();
  s->add_option("--bad", so->bad, "number of defective parts (each defect kind in turn)")->check(CLI::Range(0, 1000))->capture_default_str();
  s->add_option("--out", so->out, "folder; images go to OUT/good and OUT/bad")->required();
  s->add_option("--px-per-mm", so->px_per_mm, "camera scale")->capture_default_str();
  s->add_option("--seed", so->seed, "random seed")->capture_default_str();
  s->callback([so] { run_samples(*so); });
}

}  // namespace cell::app
