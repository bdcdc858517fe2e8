// Runs the libFuzzer harness without libFuzzer (any compiler, under the sanitizer suite too):
// seeded random mutations of valid and malformed frames, plus pure noise. FUZZ_REPLAY_RUNS sets
// the count (default FUZZ_REPLAY_DEFAULT_RUNS: 20000 unless the harness's build says fewer).
#include <cstdint>
#include <cstdlib>
#include <cstdio>
#include <random>
#include <vector>

#ifndef FUZZ_REPLAY_DEFAULT_RUNS
#define FUZZ_REPLAY_DEFAULT_RUNS 20000
#endif

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size);

namespace {

std::vector<std::uint8_t> seed_frame(std::mt19937& rng) {
  static const std::vector<std::vector<std::uint8_t>> seeds = {
      {0, 1, 0, 0, 0, 6, 1, 4, 0, 0, 0, 56},
      {0, 2, 0, 0, 0, 6, 1, 3, 0, 100, 0, 56},
      {0, 3, 0, 0, 0, 6, 1, 6, 0, 0, 0, 31},
      {0, 4, 0, 0, 0, 15, 1, 16, 0, 0, 0, 4, 8, 0, 19, 0, 7, 0, 1, 0, 2},
      {0, 5, 0, 0, 0, 6, 1, 0x17, 0, 0, 0, 1},
  };
  auto f = seeds[rng() % seeds.size()];
  const int mutations = static_cast<int>(rng() % 4);
  for (int m = 0; m < mutations; ++m) {
    switch (rng() % 3) {
      case 0: f[rng() % f.size()] = static_cast<std::uint8_t>(rng()); break;
      case 1: f.resize(rng() % (f.size() + 1)); break;
      default: f.push_back(static_cast<std::uint8_t>(rng())); break;
    }
    if (f.empty()) break;
  }
  return f;
}

}  // namespace

int main() {
  const char* env = std::getenv("FUZZ_REPLAY_RUNS");
  const long runs = env ? std::atol(env) : FUZZ_REPLAY_DEFAULT_RUNS;
  std::mt19937 rng(12345);
  for (long i = 0; i < runs; ++i) {
    std::vector<std::uint8_t> input{static_cast<std::uint8_t>(rng())};
    const int frames = 1 + static_cast<int>(rng() % 6);
    for (int k = 0; k < frames; ++k) {
      const auto f = (rng() % 8 == 0) ? std::vector<std::uint8_t>(rng() % 300, static_cast<std::uint8_t>(rng()))
                                      : seed_frame(rng);
      input.insert(input.end(), f.begin(), f.end());
    }
    LLVMFuzzerTestOneInput(input.data(), input.size());
  }
  std::printf("replayed %ld inputs\n", runs);
  return 0;
}
