#pragma once
// Helpers shared by the unit tests: scratch directories, the shared-data location, and the
// refusal a loader ends in.
#include <atomic>
#include <cstdint>
#include <exception>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "scene/load_scene.h"
#include "schedule/frame_clock.h"

namespace hardline::test {

// A fresh directory under the system temp dir, removed when the object goes away.
class ScratchDir {
 public:
  explicit ScratchDir(const std::string& tag);
  ~ScratchDir();
  const std::filesystem::path& path() const { return path_; }
  std::string file(const std::string& name) const { return (path_ / name).string(); }

 private:
  std::filesystem::path path_;
};

void write_text(const std::string& path, const std::string& text);
// ../shared/data/<relative>, or "" when the shared data is not there.
std::string shared_data(const std::string& relative);

// An injected clock that moves `step` nanoseconds at every reading (thread-safe).
struct SteppingClock {
  std::atomic<int64_t> t{0};
  int64_t step;
  explicit SteppingClock(int64_t s) : step(s) {}
  Clock source() {
    return [this] { return t.fetch_add(step) + step; };
  }
};

// Runs `fn`, expecting a SceneError, and returns its message ("" if none was thrown).
template <typename Fn>
std::string scene_error(Fn fn) {
  try {
    fn();
  } catch (const SceneError& e) {
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "expected SceneError, got another exception: " << e.what();
    return e.what();
  }
  ADD_FAILURE() << "expected SceneError, nothing was thrown";
  return "";
}

}  // namespace hardline::test
