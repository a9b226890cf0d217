// `hardline-bench`: timing programs that print one JSON object on stdout.
#include <cstdio>
#include <cstring>
#include <exception>
#include <string>

#include "bench_common.h"

namespace hardline::bench {

BenchArgs::BenchArgs(int argc, char** argv, int first, const std::vector<std::string>& known) {
  for (int i = first; i < argc; ++i) {
    std::string a = argv[i];
    if (a.rfind("--", 0) != 0 || i + 1 >= argc) throw std::invalid_argument("expected --name value, got '" + a + "'");
    a = a.substr(2);
    if (std::find(known.begin(), known.end(), a) == known.end()) throw std::invalid_argument("unknown option --" + a);
    values_[a] = argv[++i];
  }
}

std::string BenchArgs::get(const std::string& name, const std::string& fallback) const {
  auto it = values_.find(name);
  return it == values_.end() ? fallback : it->second;
}

int BenchArgs::get_int(const std::string& name, int fallback) const {
  auto it = values_.find(name);
  if (it == values_.end()) return fallback;
  size_t used = 0;
  int v = 0;
  try {
    v = std::stoi(it->second, &used);
  } catch (const std::exception&) {  // no digits, or out of int's range: std::stoi's own message is "stoi"
    used = 0;
  }
  if (used == 0 || used != it->second.size())
    throw std::invalid_argument("--" + name + " expects a whole number, got '" + it->second + "'");
  return v;
}

}  // namespace hardline::bench

int main(int argc, char** argv) {
  const char* usage =
      "usage: hardline-bench <benchmark> [options]\n"
      "  trace --scene PATH [--width W --height H --threads N --frames N --orbit AZ,EL,DIST]\n"
      "        hardline's full-quality path (primary + Lambert) against bare Embree loops\n"
      "  featurebuf --scene PATH [--width W --height H --threads N --views N --scale S]\n"
      "        the feature-buffer path per view: depth buffer, lines, visibility, feature buffer\n"
      "  reuse --scene PATH [--width W --height H --threads N --views N --stride K --step-deg D --scale S]\n"
      "        sample reuse alone: keeping a view's samples and reprojecting them into the next\n";
  if (argc < 2 || !std::strcmp(argv[1], "--help")) {
    std::fputs(usage, argc < 2 ? stderr : stdout);
    return argc < 2 ? 2 : 0;
  }
  try {
    const std::string which = argv[1];
    if (which == "trace") return hardline::bench::trace_bench(argc, argv);
    if (which == "lines") return hardline::bench::lines_bench(argc, argv);
    if (which == "reconstruct") return hardline::bench::reconstruct_bench(argc, argv);
    if (which == "featurebuf") return hardline::bench::featurebuf_bench(argc, argv);
    if (which == "deadline") return hardline::bench::deadline_bench(argc, argv);
    if (which == "reuse") return hardline::bench::reuse_bench(argc, argv);
    std::fprintf(stderr, "hardline-bench: unknown benchmark '%s'\n%s", which.c_str(), usage);
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "hardline-bench: error: %s\n", e.what());
    return 1;
  }
}
