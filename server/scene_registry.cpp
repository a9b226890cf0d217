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
  }
  thread_ = std::thread([this] { worker(); });
}

SceneRegistry::~SceneRegistry() { stop(); }

void SceneRegistry::stop() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
    jobs_.clear();
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

size_t SceneRegistry::start() {
  std::lock_guard lock(mutex_);
  size_t queued = 0;
  for (const std::string& b : builtin_scene_names()) {
    Entry e;
    e.listing.name = "builtin:" + b;
    e.listing.origin = "builtin";
    e.listing.state = "queued";
    entries_[e.listing.name] = e;
    queue({e.listing.name, false});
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
    entries_[name] = e;
    queue({name, false});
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

SceneListing SceneRegistry::upload(const std::string& name, const std::string& extension, const std::string& bytes) {
  if (!protocol::valid_scene_name(name) || name.rfind("builtin:", 0) == 0)
    throw ProtocolError(ErrorCode::InvalidSceneName, "'" + name + "' is not a scene name (1-64 of A-Z a-z 0-9 _ . -)");
  const std::string ext = lower(extension.empty() || extension[0] == '.' ? extension : "." + extension);
  if (!supported_extension(ext))
    throw ProtocolError(ErrorCode::InvalidField, "format '" + extension + "' is not one of gltf, glb, ply, obj, off, stl");
  if (bytes.size() > options_.max_upload_bytes)
    throw ProtocolError(ErrorCode::MessageTooLarge, "upload of " + std::to_string(bytes.size()) + " bytes, limit " +
                                                        std::to_string(options_.max_upload_bytes));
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
  {
    const fs::path tmp = path.string() + ".part";
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    if (!f) throw ProtocolError(ErrorCode::Internal, "cannot write the upload");
    f.write(bytes.data(), std::streamsize(bytes.size()));
    f.close();
    if (!f) throw ProtocolError(ErrorCode::Internal, "cannot write the upload");
    fs::rename(tmp, path, ec);
    if (ec) throw ProtocolError(ErrorCode::Internal, "cannot store the upload: " + ec.message());
  }
  Entry e;
  e.listing.name = name;
  e.listing.origin = "upload";
  e.listing.state = "queued";
  e.listing.bytes = bytes.size();
  e.path = path.string();
  entries_[name] = e;
  queue({name, false});
  return e.listing;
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
      build_features(job.name);
    else
      load(job.name);
  }
}

void SceneRegistry::load(const std::string& name) {
  std::string path;
  {
    std::lock_guard lock(mutex_);
    auto it = entries_.find(name);
    if (it == entries_.end()) return;
    it->second.listing.state = "loading";
    path = it->second.path;
  }
  const auto t0 = std::chrono::steady_clock::now();
  auto set_step = [&](const std::string& step) {
    std::lock_guard lock(mutex_);
    if (auto it = entries_.find(name); it != entries_.end()) it->second.listing.step = step;
  };
  std::string origin;
  {
    std::lock_guard lock(mutex_);
    if (auto it = entries_.find(name); it != entries_.end()) origin = it->second.listing.origin;
  }
  try {
    LoadOptions lo = options_.limits;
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
    auto it = entries_.find(name);
    if (it == entries_.end()) return;
    it->second.resident = resident;
    it->second.listing.state = "ready";
    it->second.listing.triangles = scene->triangle_count();
    it->second.listing.load_ms = ms_since(t0);
    if (!options_.quiet)
      std::fprintf(stderr, "scenes: %s ready (%zu triangles, %.0f ms)\n", name.c_str(), scene->triangle_count(),
                   it->second.listing.load_ms);
    if (options_.feature_cache) {
      it->second.listing.features = "queued";
      queue({name, true});
    }
  } catch (const std::exception& ex) {
    // Clients get the loader's own words on the file's name; a library's message (which can
    // quote the file or name server paths) only the log.
    const auto* scene_error = dynamic_cast<const SceneError*>(&ex);
    const std::string file = path.empty() ? name : std::filesystem::path(path).filename().string();
    std::lock_guard lock(mutex_);
    if (auto it = entries_.find(name); it != entries_.end()) {
      it->second.listing.state = "error";
      it->second.listing.error =
          file + ": " + (scene_error ? scene_error->problem() : std::string("the scene could not be loaded (the server's log says why)"));
      it->second.listing.load_ms = ms_since(t0);
    }
    if (!options_.quiet) std::fprintf(stderr, "scenes: %s failed: %s\n", name.c_str(), ex.what());
  } catch (...) {
    std::lock_guard lock(mutex_);
    if (auto it = entries_.find(name); it != entries_.end()) {
      it->second.listing.state = "error";
      it->second.listing.error = "unknown failure while loading";
    }
  }
}

void SceneRegistry::build_features(const std::string& name) {
  std::shared_ptr<const ResidentScene> resident;
  {
    std::lock_guard lock(mutex_);
    auto it = entries_.find(name);
    if (it == entries_.end() || !it->second.resident) return;
    resident = it->second.resident;
    it->second.listing.features = "building";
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
  auto it = entries_.find(name);
  if (it == entries_.end()) return;
  it->second.listing.features = state;
  if (next) it->second.resident = next;  // sessions pick it up with their next frame
}

}  // namespace hardline
