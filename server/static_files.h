#pragma once
// The browser viewer (client/web), compiled into the binary at build time (server/CMakeLists.txt
// generates static_files_data.cpp), so `hardline serve` needs no data directory at run time.
#include <optional>
#include <string_view>

namespace hardline {

struct StaticFile {
  std::string_view name;          // "index.html", "main.js", ...
  std::string_view content_type;  // "text/javascript; charset=utf-8", ...
  std::string_view body;
};

// The file served at an HTTP path: "/" is index.html, "/web/NAME" is NAME. Names are looked up
// in the compiled-in table, never used as paths: anything else (traversal, encoded slashes,
// subfolders) is nothing.
std::optional<StaticFile> find_static_file(std::string_view path);

}  // namespace hardline
