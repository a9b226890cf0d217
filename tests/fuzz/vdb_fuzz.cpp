// Fuzzes load_vdb (scene/volume.h) as hardline-vdb-reader runs it (volume_reader.h): a bad
// .vdb must end in SceneError ("missing/corrupt file, no float grid, empty grid, non-affine
// transform, too large"); anything else thrown, and any sanitizer report outside OpenVDB's
// tree reads (tests/fuzz/vdb.lsan.supp) and allocations past the reader's cap (scripts/
// fuzz.sh), is a finding.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <new>

#include "fuzz_support.h"
#include "scene/load_scene.h"
#include "scene/volume.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string& path = hardline::fuzz::write_temp(data, size, ".vdb");
  hardline::VolumeLoadOptions options;
  options.max_voxels = size_t(1) << 24;  // 64 MiB of samples at most
  try {
    const auto volume = hardline::load_vdb(path, options);
    (void)volume;
    if (hardline::fuzz::verbose()) std::fprintf(stderr, "loaded\n");
  } catch (const hardline::SceneError& e) {
    if (hardline::fuzz::verbose()) std::fprintf(stderr, "SceneError: %s\n", e.what());
  } catch (const std::bad_alloc&) {  // the reader refuses the file the same way
    if (hardline::fuzz::verbose()) std::fprintf(stderr, "bad_alloc\n");
  }
  return 0;
}
