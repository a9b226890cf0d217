#pragma once
// Loading a scene from a file (glTF via tinygltf; PLY/OBJ/OFF/STL via OpenMesh) or from
// the procedural builtins. Every failure is a SceneError naming the source and the problem.
#include <atomic>
#include <cstddef>
#include <functional>
#include <stdexcept>
#include <optional>
#include <string>
#include <vector>

#include "scene/scene_data.h"

namespace hardline {

// what() names the source and the problem, with a library's own words (`detail`) after it;
// problem() is only the loader's words, which carry no file content and no server path, for
// what a remote client is told (the rest goes to the log).
class SceneError : public std::runtime_error {
 public:
  SceneError(const std::string& source, const std::string& problem, const std::string& detail = "")
      : std::runtime_error(source + ": " + printable(problem) + (detail.empty() ? "" : " (" + detail + ")")),
        problem_(printable(problem)), detail_(detail) {}
  const std::string& problem() const { return problem_; }
  const std::string& detail() const { return detail_; }  // the library's own words, for logs
  // The problem goes to clients in JSON: a byte quoted from a file that is not printable
  // ASCII (invalid UTF-8 among them) is shown as '?'.
  static std::string printable(std::string text) {
    for (char& c : text) c = (c >= 0x20 && c < 0x7f) || c == '\n' ? c : '?';
    return text;
  }

 private:
  std::string problem_;
  std::string detail_;
};

struct LoadOptions {
  // Limits counted as the file is read (after instancing and polygon fan-out), each checked
  // before the memory it stands for is allocated; past one, the scene is refused.
  size_t max_triangles = 50'000'000;
  size_t max_vertices = 50'000'000;
  size_t max_texture_pixels = size_t(1) << 26;  // all textures' texels together
  size_t max_voxels = size_t(1) << 28;          // a volume's dense sample box
  // Where a glTF file's external buffers and images may be read from: files inside this
  // folder only (resolved, symbolic links included). Empty: none, the file must be
  // self-contained (a .glb with its buffers, data: URIs), as an upload must be. Unset: the
  // file's own folder (a file on the command line).
  std::optional<std::string> resource_root;
  // A .vdb is read by this program in a process of its own (volume_reader.h) when set (the
  // server and the CLI set hardline-vdb-reader), else here.
  std::string volume_reader;
  // Set while a load runs: the load stops at its next step (a volume reader is killed) and
  // throws SceneError.
  const std::atomic<bool>* cancel = nullptr;
};

// Throws SceneError "loading was cancelled" once `cancel` is set (LoadOptions::cancel).
inline void throw_if_cancelled(const std::string& source, const std::atomic<bool>* cancel) {
  if (cancel && cancel->load()) throw SceneError(source, "loading was cancelled");
}

// One finished step of loading, with its wall time; reported as it completes.
struct LoadStep {
  std::string name;  // "read", "convert", "validate", "normals", ...
  double ms = 0.0;
};
using LoadProgress = std::function<void(const LoadStep&)>;

// Loads `source`: a file path (by extension) or "builtin:NAME". Throws SceneError.
SceneData load_scene(const std::string& source, const LoadOptions& options = {},
                     const LoadProgress& progress = {});

// Format-specific entry points (load_scene dispatches to these).
SceneData load_gltf(const std::string& path, const LoadOptions& options, const LoadProgress& progress);
SceneData load_openmesh(const std::string& path, const LoadOptions& options, const LoadProgress& progress);
SceneData builtin_scene(const std::string& name);  // "default"; throws SceneError if unknown
std::vector<std::string> builtin_scene_names();

// Checks a loaded scene: at least one triangle (or a volume), finite vertices, indices in range, the
// triangle limit, material/texture indices valid. Computes missing or invalid normals
// (area-weighted). Throws SceneError naming `data.source`.
void validate_and_complete(SceneData& data, const LoadOptions& options);

}  // namespace hardline
