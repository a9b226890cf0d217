// load_scene: picks the loader for a source, then validates, timing each step.
#include "scene/load_scene.h"
#include "scene/volume_reader.h"

#include "scene/volume.h"

#include <algorithm>
#include <cctype>
#include <chrono>
#include <filesystem>
#include <system_error>

namespace hardline {
namespace {

constexpr const char* kBuiltinPrefix = "builtin:";
constexpr const char* kSupported = ".gltf, .glb (glTF 2.0), .ply, .obj, .off, .stl (OpenMesh), .vdb (OpenVDB volume), or builtin:NAME";

std::string lower_extension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext;
}

// Checked here so every format reports a missing file the same way.
void require_regular_file(const std::string& path) {
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  if (!std::filesystem::exists(status)) throw SceneError(path, "file not found");
  if (std::filesystem::is_directory(status)) throw SceneError(path, "is a directory, not a scene file");
  if (!std::filesystem::is_regular_file(status)) throw SceneError(path, "is not a regular file");
}

SceneData load_by_kind(const std::string& source, const LoadOptions& options, const LoadProgress& progress) {
  if (source.rfind(kBuiltinPrefix, 0) == 0) {
    const auto start = std::chrono::steady_clock::now();
    SceneData data = builtin_scene(source.substr(std::char_traits<char>::length(kBuiltinPrefix)));
    const std::chrono::duration<double, std::milli> ms = std::chrono::steady_clock::now() - start;
    if (progress) progress({"generate", ms.count()});
    return data;
  }
  require_regular_file(source);
  const std::string ext = lower_extension(source);
  const bool gltf = ext == ".gltf" || ext == ".glb";
  const bool openmesh = ext == ".ply" || ext == ".obj" || ext == ".off" || ext == ".stl";
  if (ext == ".vdb") {  // a volume scene: the float grid, no meshes
    const auto start = std::chrono::steady_clock::now();
    SceneData data;
    if (options.volume_reader.empty()) {
      data.volume = load_vdb(source, VolumeLoadOptions{options.max_voxels});
    } else {
      VolumeReaderOptions reader;
      reader.program = options.volume_reader;
      reader.max_voxels = options.max_voxels;
      reader.cancel = options.cancel;
      data.volume = load_vdb_isolated(source, reader);
    }
    const std::chrono::duration<double, std::milli> ms = std::chrono::steady_clock::now() - start;
    if (progress) progress({"read", ms.count()});
    return data;
  }
  if (!gltf && !openmesh)
    throw SceneError(source, "unsupported file type '" + ext + "'; supported: " + kSupported);
  return gltf ? load_gltf(source, options, progress) : load_openmesh(source, options, progress);
}

}  // namespace

SceneData load_scene(const std::string& source, const LoadOptions& options, const LoadProgress& progress) {
  // A cancelled load stops at the end of its current step.
  const LoadProgress step = [&](const LoadStep& s) {
    throw_if_cancelled(source, options.cancel);
    if (progress) progress(s);
  };
  throw_if_cancelled(source, options.cancel);
  SceneData data = load_by_kind(source, options, step);
  data.source = source;
  const auto start = std::chrono::steady_clock::now();
  validate_and_complete(data, options);
  const std::chrono::duration<double, std::milli> ms = std::chrono::steady_clock::now() - start;
  step({"validate", ms.count()});
  return data;
}

}  // namespace hardline
