#pragma once
// Small helpers shared by the benchmark programs: options, timing, medians.
#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <map>
#include <set>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "cli/args.h"
#include "common/stopwatch.h"
#include "protocol/percentile.h"

namespace hardline::bench {

// A benchmark's options: --name value pairs (cli/args.h); unknown names are refused so a typo
// never runs the wrong benchmark.
inline CliArgs bench_args(int argc, char** argv, const std::set<std::string>& known) {
  return CliArgs(argc, argv, 2, known);
}

using protocol::percentile;  // protocol/percentile.h: the one definition

// A checksum as 16 hex digits, so two runs' outputs can be compared by eye.
inline std::string hex64(uint64_t v) {
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(v));
  return hex;
}

int trace_bench(int argc, char** argv);
int lines_bench(int argc, char** argv);
int reconstruct_bench(int argc, char** argv);
int featurebuf_bench(int argc, char** argv);
int deadline_bench(int argc, char** argv);
int reuse_bench(int argc, char** argv);

}  // namespace hardline::bench
