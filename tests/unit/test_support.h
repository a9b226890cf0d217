#pragma once
// Helpers shared by the unit tests: scratch directories and the shared-data location.
#include <filesystem>
#include <string>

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

}  // namespace hardline::test
