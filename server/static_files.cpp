#include "static_files.h"

#include <cstddef>
#include <cstdint>

namespace hardline {

// Generated from client/web/* by server/CMakeLists.txt (static_files_data.cpp).
struct EmbeddedFile {
  const char* name;
  const unsigned char* data;
  size_t size;
};
extern const EmbeddedFile kEmbeddedWebFiles[];
extern const size_t kEmbeddedWebFileCount;

namespace {

std::string_view content_type_of(std::string_view name) {
  auto ends = [&](std::string_view ext) {
    return name.size() >= ext.size() && name.substr(name.size() - ext.size()) == ext;
  };
  if (ends(".html")) return "text/html; charset=utf-8";
  if (ends(".js") || ends(".mjs")) return "text/javascript; charset=utf-8";
  if (ends(".css")) return "text/css; charset=utf-8";
  if (ends(".json")) return "application/json";
  if (ends(".svg")) return "image/svg+xml";
  if (ends(".png")) return "image/png";
  if (ends(".ico")) return "image/x-icon";
  return "application/octet-stream";
}

}  // namespace

std::optional<StaticFile> find_static_file(std::string_view path) {
  std::string_view name;
  if (path == "/") {
    name = "index.html";
  } else if (path.rfind("/web/", 0) == 0) {
    name = path.substr(5);
  } else {
    return std::nullopt;
  }
  for (size_t i = 0; i < kEmbeddedWebFileCount; ++i) {
    const EmbeddedFile& f = kEmbeddedWebFiles[i];
    if (name == f.name)
      return StaticFile{f.name, content_type_of(f.name),
                        std::string_view(reinterpret_cast<const char*>(f.data), f.size)};
  }
  return std::nullopt;
}

}  // namespace hardline
