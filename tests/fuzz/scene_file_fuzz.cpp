// Fuzzes load_scene on a file of one format (HARDLINE_FUZZ_EXT: .ply, .obj, .off, .stl
// through OpenMesh; .glb, .gltf through tinygltf), the path a scene upload takes. A bad
// file must end in SceneError (load_scene.h: "Every failure is a SceneError"); anything
// else thrown, and any sanitizer report, is a finding.
#include <cstddef>
#include <cstdint>
#include <cstdio>

#include "fuzz_support.h"
#include "scene/load_scene.h"

#ifndef HARDLINE_FUZZ_EXT
#error "HARDLINE_FUZZ_EXT must name the file extension, e.g. \".ply\""
#endif

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string& path = hardline::fuzz::write_temp(data, size, HARDLINE_FUZZ_EXT);
  hardline::LoadOptions options;
  options.max_triangles = 1'000'000;  // small enough that an accepted file cannot exhaust memory
  options.resource_root = std::string();  // as for an upload: no external buffer or image is read
  try {
    const hardline::SceneData scene = hardline::load_scene(path, options);
    (void)scene;
    if (hardline::fuzz::verbose()) std::fprintf(stderr, "loaded\n");
  } catch (const hardline::SceneError& e) {
    if (hardline::fuzz::verbose()) std::fprintf(stderr, "SceneError: %s\n", e.what());
  }
  return 0;
}
