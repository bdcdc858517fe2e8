// Shows that safe_input::apply_opencv_pixel_limit puts OpenCV's own pixel limit in force: the
// probe decodes a real 5000x5000 PNG (25 Mpx, over the 16 Mpx limit) with cv::imdecode, skipping
// our header check. Exit 0: OpenCV refused it on its size; 1: it decoded it; 2: set-up failed.
// With --without-limit the probe does not apply the limit (the control case: it must decode).
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "safe_input/image.hpp"

int main(int argc, char** argv) {
  const bool apply = !(argc > 1 && std::strcmp(argv[1], "--without-limit") == 0);
  if (apply) {
    const std::string why = safe_input::apply_opencv_pixel_limit(argv);
    if (!why.empty()) {
      std::fprintf(stderr, "probe: %s\n", why.c_str());
      return 2;
    }
  }
  const char* env = std::getenv("OPENCV_IO_MAX_IMAGE_PIXELS");
  std::printf("OPENCV_IO_MAX_IMAGE_PIXELS=%s\n", env ? env : "(unset)");
  std::vector<unsigned char> png;
  if (!cv::imencode(".png", cv::Mat(5000, 5000, CV_8UC1, cv::Scalar(7)), png)) return 2;
  try {
    const cv::Mat m = cv::imdecode(png, cv::IMREAD_GRAYSCALE);
    std::printf("decoded %dx%d\n", m.cols, m.rows);
    return m.empty() ? 2 : 1;
  } catch (const cv::Exception& e) {
    const bool on_size = std::string(e.what()).find("CV_IO_MAX_IMAGE_PIXELS") != std::string::npos;
    std::printf("refused: %s\n", on_size ? "over OpenCV's pixel limit" : e.what());
    return on_size ? 0 : 2;
  }
}
