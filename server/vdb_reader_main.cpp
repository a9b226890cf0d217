// hardline-vdb-reader FILE MAX_VOXELS: reads one .vdb for a server or `hardline render` and
// writes its dense samples to stdout (scene/volume_reader.h). Not meant to be run by hand.
#include <cstdio>
#include <cstdlib>
#include <string>

#include "scene/volume_reader.h"

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: hardline-vdb-reader FILE MAX_VOXELS (run by hardline, not by hand)\n");
    return 64;
  }
  char* end = nullptr;
  const unsigned long long voxels = std::strtoull(argv[2], &end, 10);
  if (!end || *end != '\0' || voxels == 0) {
    std::fprintf(stderr, "hardline-vdb-reader: MAX_VOXELS must be a positive integer\n");
    return 64;
  }
  const int status = hardline::run_volume_reader(argv[1], size_t(voxels), 1);
  // Out at once: what OpenVDB leaked of a refused file ends with the process, and a leak
  // checker's report at exit (sanitizer builds) would turn a refusal into a failure.
  std::fflush(stdout);
  std::fflush(stderr);
  std::_Exit(status);
}
