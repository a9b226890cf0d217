// `hardline lines` (issue 3): in progress.
#include <cstdio>
#include "commands.h"
namespace hardline {
int lines_command(int, char**) {
  std::fprintf(stderr, "hardline lines: not built yet\n");
  return 2;
}
}  // namespace hardline
