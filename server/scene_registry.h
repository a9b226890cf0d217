#pragma once
// The resident scenes of a server: builtin:default and every mesh file in --scenes DIR,
// loaded in the background at start and kept; uploads join them. A file that fails to
// load leaves an error entry, never a crash, and nothing resident is lost.
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "frame_renderer.h"
#include "scene/load_scene.h"
#include "scene/scene.h"

namespace hardline {

struct SceneListing {
  std::string name;
  std::string origin;  // "builtin", "dir", "upload"
  std::string state;   // "queued", "loading", "ready", "error"
  std::string step;    // the loading step last finished ("read", "convert", ..., "bvh")
  std::string error;   // for state "error"
  std::string features = "none";  // view-independent lines: "none", "queued", "building", "ready", "error"
  uint64_t triangles = 0;
  uint64_t bytes = 0;  // file size (0 for builtins)
  double load_ms = 0.0;
};

class SceneRegistry {
 public:
  struct Options {
    std::string dir;                      // --scenes DIR ("" : none; uploads go to a temp dir)
    size_t max_scenes = 64;
    LoadOptions limits;                   // the loader's limits (resource_root is set per scene)
    bool feature_cache = true;            // build the lines for adaptive sampling
    bool quiet = false;
  };

  SceneRegistry(const EmbreeDevice& device, Options options);
  ~SceneRegistry();  // stops the loader (a load in progress stops at its next step)
  SceneRegistry(const SceneRegistry&) = delete;
  SceneRegistry& operator=(const SceneRegistry&) = delete;

  // Queues builtin:default and the mesh files directly in DIR (symlinks leading out of DIR
  // get an error entry). Returns the number queued.
  size_t start();

  std::vector<SceneListing> list() const;
  // A ready scene. Throws protocol::ProtocolError: InvalidSceneName, UnknownScene, SceneNotReady.
  std::shared_ptr<const ResidentScene> get(const std::string& name) const;
  // An upload in three steps, so its body streams to disk with no lock held and no copy in
  // memory: begin_upload checks the name, format and room and reserves the name (state
  // "receiving"), returning where the body goes; finish_upload moves the written file to
  // DIR/NAME.EXT and queues its load; abandon_upload removes the file and the reservation.
  // The body's size limit is the caller's (the HTTP parser enforces it as bytes arrive).
  // Throw ProtocolError: InvalidSceneName, InvalidField (extension), SceneExists,
  // LimitExceeded (scene count), ShuttingDown, UnknownScene (deleted meanwhile), Internal.
  struct UploadTicket {
    std::string name, extension;
    std::string part_path;  // DIR/.NAME.EXT.part
    uint64_t generation = 0;
  };
  UploadTicket begin_upload(const std::string& name, const std::string& extension);
  SceneListing finish_upload(const UploadTicket& ticket, uint64_t bytes);
  void abandon_upload(const UploadTicket& ticket) noexcept;
  // Drops an uploaded scene and its file; sessions that hold it keep it until they end.
  // Throws ProtocolError: InvalidSceneName, UnknownScene, Forbidden (a builtin or a file
  // of the scenes folder), SceneNotReady (still receiving).
  void remove(const std::string& name);

  // True when nothing is queued or loading (features included); for tests and start-up logs.
  bool idle() const;
  void stop();

  static bool supported_extension(const std::string& extension);  // ".ply", ".glb", ... (lower case)

 private:
  struct Entry {
    SceneListing listing;
    std::string path;  // "" for builtins
    std::shared_ptr<const ResidentScene> resident;
    uint64_t generation = 0;  // a name deleted and uploaded again is another entry
  };
  struct Job {
    std::string name;
    bool features;  // build the feature cache instead of loading
    uint64_t generation = 0;
  };
  Entry* current(const std::string& name, uint64_t generation);  // with mutex_ held; null if gone
  void queue(Job job);  // with mutex_ held
  void worker();
  void load(const std::string& name, uint64_t generation);
  void build_features(const std::string& name, uint64_t generation);

  const EmbreeDevice& device_;
  Options options_;
  std::string upload_dir_;
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::map<std::string, Entry> entries_;
  std::deque<Job> jobs_;
  uint64_t generations_ = 0;
  bool own_upload_dir_ = false;  // a temporary folder, removed at exit
  bool busy_ = false;
  bool stopping_ = false;
  std::atomic<bool> cancel_loads_{false};  // set by stop(): the load in progress gives up
  std::thread thread_;
};

}  // namespace hardline
