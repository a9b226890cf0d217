// hardline-bench reconstruct: time of the fractal reconstruction of a frame from a sample
// set like an adaptive frame's: all of level 0, coarse levels dense, bands of fine samples.
#include <cstdio>
#include <random>

#include <nlohmann/json.hpp>
#include <tbb/global_control.h>
#include <tbb/info.h>

#include "bench_common.h"
#include "common/threads.h"
#include "reconstruct/fractal_reconstruct.h"
#include "sampling/fractal_pattern.h"

namespace hardline::bench {

int reconstruct_bench(int argc, char** argv) {
  const CliArgs args = bench_args(argc, argv, {"width", "height", "threads", "frames", "seed"});
  const int width = args.get_int("width", 1024), height = args.get_int("height", 768);
  const int threads = args.get_int("threads", 0), frames = std::max(20, args.get_int("frames", 50));
  const auto limit = limit_threads(threads);
  std::mt19937 rng(uint32_t(args.get_int("seed", 1)));
  SampleSet samples(width, height);
  size_t traced = 0;
  // Levels 0-2 everywhere, and 12 random "feature" bands traced to the finest level.
  std::vector<std::pair<int, int>> bands;
  for (int i = 0; i < 12; ++i) bands.push_back({int(rng() % uint32_t(width)), int(rng() % uint32_t(height))});
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      bool on = pattern_level(x, y) <= 2;
      for (auto [bx, by] : bands) on |= std::abs((x - bx) + (y - by)) < 3 && std::abs(x - bx) < 200;
      if (!on) continue;
      const float v[3] = {float(x) / float(width), float(y) / float(height), 0.5f};
      samples.set(x, y, v, SampleState::Traced);
      ++traced;
    }
  ImageRGBf out;
  ReconstructStats stats = reconstruct_fractal(samples, out);  // warm-up
  std::vector<double> ms;
  for (int f = 0; f < frames; ++f) {
    const auto t0 = std::chrono::steady_clock::now();
    stats = reconstruct_fractal(samples, out);
    ms.push_back(ms_since(t0));
  }
  nlohmann::json j;
  j["benchmark"] = "reconstruct";
  j["width"] = width;
  j["height"] = height;
  j["threads"] = threads > 0 ? threads : tbb::info::default_concurrency();
  j["traced_fraction"] = double(traced) / double(size_t(width) * size_t(height));
  j["anchors_filled"] = stats.anchors_filled;
  j["interpolated"] = stats.interpolated;
  j["reconstruct_ms"] = {{"median", percentile(ms, 0.5)}, {"p99", percentile(ms, 0.99)}};
  std::printf("%s\n", j.dump(2).c_str());
  return 0;
}

}  // namespace hardline::bench
