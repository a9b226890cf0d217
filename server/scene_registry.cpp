#include "scene_registry.h"

#include "common/stopwatch.h"
#include "features/volume_isosurface.h"
#include "trace/volume_render.h"

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <system_error>

#include "protocol/errors.h"
#include "protocol/messages.h"
#include "scene/load_scene.h"
#include "common/threads.h"

namespace hardline {

namespace fs = std::filesystem;
using protocol::ErrorCode;
using protocol::ProtocolError;

namespace {
std::string lower(std::string s) {
  for (char& c : s) c = char(std::tolower(static_cast<unsigned char>(c)));
  return s;
}
// True when `path` (resolved, symlinks followed) lies inside `dir` (resolved).
bool inside(const fs::path& dir, const fs::path& path) {
  std::error_code ec;
  const fs::path d = fs::weakly_canonical(dir, ec);
  if (ec) return false;
  const fs::path p = fs::weakly_canonical(path, ec);
  if (ec) return false;
  auto di = d.begin(), pi = p.begin();
  for (; di != d.end(); ++di, ++pi)
    if (pi == p.end() || *di != *pi) return false;
  return pi != p.end();
}

// Bodies of uploads that never finished (".NAME.EXT.part"); hidden names, so start() never
// lists them as scenes.
void remove_partial_uploads(const std::string& dir) {
  std::error_code ec;
  for (const auto& item : fs::directory_iterator(dir, ec)) {
    const std::string file = item.path().filename().string();
    if (file.size() > 6 && file[0] == '.' && file.ends_with(".part")) fs::remove(item.path(), ec);
  }
}
}  // namespace

bool SceneRegistry::supported_extension(const std::string& ext) {
  const std::string e = lower(ext);
  return e == ".gltf" || e == ".glb" || e == ".ply" || e == ".obj" || e == ".off" || e == ".stl" || e == ".vdb";
}

SceneRegistry::SceneRegistry(const EmbreeDevice& device, Options options)
    : device_(device), options_(std::move(options)) {
  if (!options_.dir.empty()) {
    std::error_code ec;
    if (!fs::is_directory(options_.dir, ec))
      throw std::runtime_error("--scenes " + options_.dir + ": not a directory");
    upload_dir_ = options_.dir;
  } else {
    char templ[] = "/tmp/hardline-uploads-XXXXXX";
    if (!mkdtemp(templ)) throw std::runtime_error("cannot create an upload directory in /tmp");
    upload_dir_ = templ;
    own_upload_dir_ = true;
  }
  remove_partial_uploads(upload_dir_);  // a previous run's, cut off mid-body
  thread_ = std::thread([this] { worker(); });
}

SceneRegistry::~SceneRegistry() { stop(); }

void SceneRegistry::stop() {
  {
    std::lock_guard lock(mutex_);
    if (stopping_) return;
    stopping_ = true;
    jobs_.clear();
  }
  cancel_loads_ = true;
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
  std::error_code ec;
  if (own_upload_dir_) fs::remove_all(upload_dir_, ec);
  else remove_partial_uploads(upload_dir_);
}

size_t SceneRegistry::start() {
  std::lock_guard lock(mutex_);
  size_t queued = 0;
  for (const std::string& b : builtin_scene_names()) {
    Entry e;
    e.listing.name = "builtin:" + b;
    e.listing.origin = "builtin";
    e.listing.state = "queued";
    e.generation = ++generations_;
    entries_[e.listing.name] = e;
    queue({e.listing.name, false, e.generation});
    ++queued;
  }
  if (options_.dir.empty()) return queued;
  std::vector<fs::path> files;
  std::error_code ec;
  for (const auto& item : fs::directory_iterator(options_.dir, ec)) {
    const fs::path p = item.path();
    if (!supported_extension(p.extension().string())) continue;
    files.push_back(p);
  }
  std::sort(files.begin(), files.end());
  for (const fs::path& p : files) {
    std::string name = p.stem().string();
    if (!protocol::valid_scene_name(name) || entries_.count(name)) name = p.filename().string();
    if (!protocol::valid_scene_name(name) || entries_.count(name)) {
      if (!options_.quiet) std::fprintf(stderr, "scenes: skipping %s (no usable scene name)\n", p.c_str());
      continue;
    }
    if (entries_.size() >= options_.max_scenes) {
      if (!options_.quiet) std::fprintf(stderr, "scenes: skipping %s (over %zu scenes)\n", p.c_str(), options_.max_scenes);
      continue;
    }
    Entry e;
    e.listing.name = name;
    e.listing.origin = "dir";
    e.path = p.string();
    std::error_code size_ec;
    e.listing.bytes = fs::file_size(p, size_ec);
    if (!inside(options_.dir, p)) {
      e.listing.state = "error";
      e.listing.error = "the file lies outside the scenes directory (symbolic link)";
      entries_[name] = e;
      continue;
    }
    e.listing.state = "queued";
    e.generation = ++generations_;
    entries_[name] = e;
    queue({name, false, e.generation});
    ++queued;
  }
  return queued;
}

void SceneRegistry::queue(Job job) {
  // Loads before feature caches: a scene becomes usable before any scene gets its lines.
  if (job.features) {
    jobs_.push_back(job);
  } else {
    auto it = jobs_.begin();
    while (it != jobs_.end() && !it->features) ++it;
    jobs_.insert(it, job);
  }
  cv_.notify_all();
}

std::vector<SceneListing> SceneRegistry::list() const {
  std::lock_guard lock(mutex_);
  std::vector<SceneListing> out;
  for (const auto& [name, e] : entries_) out.push_back(e.listing);
  return out;
}

std::shared_ptr<const ResidentScene> SceneRegistry::get(const std::string& name) const {
  if (!protocol::valid_scene_name(name))
    throw ProtocolError(ErrorCode::InvalidSceneName, "'" + name + "' is not a scene name");
  std::lock_guard lock(mutex_);
  auto it = entries_.find(name);
  if (it == entries_.end()) throw ProtocolError(ErrorCode::UnknownScene, "no scene named '" + name + "'");
  const Entry& e = it->second;
  if (e.listing.state == "error")
    throw ProtocolError(ErrorCode::SceneNotReady, "scene '" + name + "' failed to load: " + e.listing.error);
  if (!e.resident) throw ProtocolError(ErrorCode::SceneNotReady, "scene '" + name + "' is " + e.listing.state);
  return e.resident;
}

bool SceneRegistry::idle() const {
  std::lock_guard lock(mutex_);
  return jobs_.empty() && !busy_;
}

SceneRegistry::Entry* SceneRegistry::current(const std::string& name, uint64_t generation) {
  auto it = entries_.find(name);
  return it != entries_.end() && it->second.generation == generation ? &it->second : nullptr;
}

SceneRegistry::UploadTicket SceneRegistry::begin_upload(const std::string& name, const std::string& extension) {
  if (!protocol::valid_scene_name(name) || name.rfind("builtin:", 0) == 0)
    throw ProtocolError(ErrorCode::InvalidSceneName, "'" + name + "' is not a scene name (1-64 of A-Z a-z 0-9 _ . -)");
  const std::string ext = lower(extension.empty() || extension[0] == '.' ? extension : "." + extension);
  if (!supported_extension(ext))
    throw ProtocolError(ErrorCode::InvalidField,
                        "format '" + extension + "' is not one of gltf, glb, ply, obj, off, stl, vdb");
  const fs::path path = fs::path(upload_dir_) / (name + ext);
  if (!inside(upload_dir_, path)) throw ProtocolError(ErrorCode::InvalidSceneName, "'" + name + "' leaves the directory");
  std::lock_guard lock(mutex_);
  if (stopping_) throw ProtocolError(ErrorCode::ShuttingDown, "the server is stopping");
  auto it = entries_.find(name);
  // An entry that failed may be replaced; anything else keeps its name.
  if (it != entries_.end() && !(it->second.listing.state == "error" && it->second.listing.origin == "upload"))
    throw ProtocolError(ErrorCode::SceneExists, "a scene named '" + name + "' exists");
  if (it == entries_.end() && entries_.size() >= options_.max_scenes)
    throw ProtocolError(ErrorCode::LimitExceeded, "the server holds " + std::to_string(options_.max_scenes) +
                                                      " scenes, its limit");
  std::error_code ec;
  if (it == entries_.end() && fs::exists(path, ec))
    throw ProtocolError(ErrorCode::SceneExists, "a file for '" + name + ext + "' exists in the scenes directory");
  if (it != entries_.end() && !it->second.path.empty()) fs::remove(it->second.path, ec);  // the failed one's
  Entry e;
  e.listing.name = name;
  e.listing.origin = "upload";
  e.listing.state = "receiving";
  e.generation = ++generations_;
  entries_[name] = e;
  return {name, ext, (fs::path(upload_dir_) / ("." + name + ext + ".part")).string(), e.generation};
}

SceneListing SceneRegistry::finish_upload(const UploadTicket& t, uint64_t bytes) {
  const fs::path path = fs::path(upload_dir_) / (t.name + t.extension);
  std::error_code ec;
  fs::rename(t.part_path, path, ec);  // no lock held: a slow disk stalls no stream
  if (ec) {
    abandon_upload(t);
    throw ProtocolError(ErrorCode::Internal, "cannot store the upload");
  }
  std::lock_guard lock(mutex_);
  Entry* e = current(t.name, t.generation);
  if (!e || stopping_) {  // deleted while its body arrived, or the server is stopping
    fs::remove(path, ec);
    if (e) entries_.erase(t.name);
    throw ProtocolError(stopping_ ? ErrorCode::ShuttingDown : ErrorCode::UnknownScene,
                        "the upload of '" + t.name + "' was cancelled");
  }
  e->listing.state = "queued";
  e->listing.bytes = bytes;
  e->path = path.string();
  queue({t.name, false, t.generation});
  return e->listing;
}

void SceneRegistry::abandon_upload(const UploadTicket& t) noexcept {
  std::error_code ec;
  fs::remove(t.part_path, ec);
  std::lock_guard lock(mutex_);
  if (Entry* e = current(t.name, t.generation); e && e->listing.state == "receiving") entries_.erase(t.name);
}

void SceneRegistry::remove(const std::string& name) {
  if (!protocol::valid_scene_name(name))
    throw ProtocolError(ErrorCode::InvalidSceneName, "'" + name + "' is not a scene name");
  std::string path;
  {
    std::lock_guard lock(mutex_);
    auto it = entries_.find(name);
    if (it == entries_.end()) throw ProtocolError(ErrorCode::UnknownScene, "no scene named '" + name + "'");
    if (it->second.listing.origin != "upload")
      throw ProtocolError(ErrorCode::Forbidden, "'" + name + "' is a " + it->second.listing.origin +
                                                    " scene; only uploads are deleted over the network");
    if (it->second.listing.state == "receiving")
      throw ProtocolError(ErrorCode::SceneNotReady, "'" + name + "' is still being received");
    path = it->second.path;
    entries_.erase(it);  // a load in progress finds its generation gone and drops its result
  }
  std::error_code ec;
  if (!path.empty()) fs::remove(path, ec);
}

void SceneRegistry::worker() {
  name_this_thread("hl-scenes");
  for (;;) {
    Job job;
    {
      std::unique_lock lock(mutex_);
      busy_ = false;
      cv_.wait(lock, [&] { return stopping_ || !jobs_.empty(); });
      if (stopping_) return;
      job = jobs_.front();
      jobs_.pop_front();
      busy_ = true;
    }
    if (job.features)
      build_features(job.name, job.generation);
    else
      load(job.name, job.generation);
  }
}

void SceneRegistry::load(const std::string& name, uint64_t generation) {
  std::string path, origin;
  {
    std::lock_guard lock(mutex_);
    Entry* e = current(name, generation);
    if (!e) return;
    e->listing.state = "loading";
    path = e->path;
    origin = e->listing.origin;
  }
  const auto t0 = std::chrono::steady_clock::now();
  auto set_step = [&](const std::string& step) {
    std::lock_guard lock(mutex_);
    if (Entry* e = current(name, generation)) e->listing.step = step;
  };
  try {
    LoadOptions lo = options_.limits;
    lo.cancel = &cancel_loads_;
    // An upload must be self-contained; a file of the scenes folder may name files in it.
    lo.resource_root = origin == "upload" || options_.dir.empty() ? std::string() : options_.dir;
    const std::string source = path.empty() ? name : path;
    SceneData data = load_scene(source, lo, [&](const LoadStep& s) { set_step(s.name); });
    auto scene = Scene::build(device_, std::move(data));
    set_step("bvh");
    auto resident = std::make_shared<ResidentScene>();
    resident->name = name;
    resident->scene = scene;
    std::lock_guard lock(mutex_);
    Entry* e = current(name, generation);
    if (!e) return;
    e->resident = resident;
    e->listing.state = "ready";
    e->listing.triangles = scene->triangle_count();
    e->listing.load_ms = ms_since(t0);
    if (!options_.quiet)
      std::fprintf(stderr, "scenes: %s ready (%zu triangles, %.0f ms)\n", name.c_str(), scene->triangle_count(),
                   e->listing.load_ms);
    if (options_.feature_cache) {
      e->listing.features = "queued";
      queue({name, true, generation});
    }
  } catch (const std::exception& ex) {
    // Clients get the loader's own words on the file's name; a library's message (which can
    // quote the file or name server paths) only the log.
    const auto* scene_error = dynamic_cast<const SceneError*>(&ex);
    const std::string file = path.empty() ? name : std::filesystem::path(path).filename().string();
    std::lock_guard lock(mutex_);
    if (Entry* e = current(name, generation)) {
      e->listing.state = "error";
      e->listing.error =
          file + ": " + (scene_error ? scene_error->problem() : std::string("the scene could not be loaded (the server's log says why)"));
      e->listing.load_ms = ms_since(t0);
    }
    if (!options_.quiet) std::fprintf(stderr, "scenes: %s failed: %s\n", name.c_str(), ex.what());
    std::error_code ec;
    if (origin == "upload") fs::remove(path, ec);  // the error entry stays; the file would load at the next start
  } catch (...) {
    std::lock_guard lock(mutex_);
    if (Entry* e = current(name, generation)) {
      e->listing.state = "error";
      e->listing.error = "unknown failure while loading";
    }
  }
}

void SceneRegistry::build_features(const std::string& name, uint64_t generation) {
  std::shared_ptr<const ResidentScene> resident;
  {
    std::lock_guard lock(mutex_);
    Entry* e = current(name, generation);
    if (!e || !e->resident) return;
    resident = e->resident;
    e->listing.features = "building";
  }
  std::string state = "ready";
  std::shared_ptr<ResidentScene> next;
  try {
    // Volumes: the lines of the default transfer function; a session that sets another one
    // builds its own (server/frame_renderer.cpp).
    const SceneData& data = resident->scene->data();
    auto cache = std::make_shared<const FeatureCache>(build_scene_feature_cache(data, default_volume_style()->tf()));
    next = std::make_shared<ResidentScene>(*resident);
    next->features = cache;
  } catch (const std::exception& ex) {
    state = "error";
    if (!options_.quiet) std::fprintf(stderr, "scenes: %s: no feature lines: %s\n", name.c_str(), ex.what());
  }
  std::lock_guard lock(mutex_);
  Entry* e = current(name, generation);
  if (!e) return;
  e->listing.features = state;
  if (next) e->resident = next;  // sessions pick it up with their next frame
}

}  // namespace hardline
