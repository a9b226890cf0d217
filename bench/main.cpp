// `hardline-bench`: timing programs that print one JSON object on stdout.
#include <cstdio>
#include <cstring>
#include <exception>
#include <string>

#include "bench_common.h"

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
  } catch (const hardline::UsageError& e) {
    std::fprintf(stderr, "hardline-bench %s: %s\n(see hardline-bench --help)\n", argv[1], e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "hardline-bench: error: %s\n", e.what());
    return 1;
  }
}
