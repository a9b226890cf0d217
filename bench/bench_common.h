#pragma once
// Small helpers shared by the benchmark programs: options, timing, medians.
#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "common/stopwatch.h"
#include "protocol/percentile.h"

namespace hardline::bench {

// --name value pairs; unknown names are refused so a typo never runs the wrong benchmark.
class BenchArgs {
 public:
  BenchArgs(int argc, char** argv, int first, const std::vector<std::string>& known);
  std::string get(const std::string& name, const std::string& fallback) const;
  int get_int(const std::string& name, int fallback) const;
  bool has(const std::string& name) const { return values_.count(name) != 0; }

 private:
  std::map<std::string, std::string> values_;
};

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
