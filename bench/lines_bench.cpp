// hardline-bench lines (issue 3): in progress.
#include <cstdio>
#include "bench_common.h"
namespace hardline::bench {
int lines_bench(int, char**) {
  std::fprintf(stderr, "hardline-bench lines: not built yet\n");
  return 2;
}
}  // namespace hardline::bench
