#pragma once
// Shared by the file-format fuzzers: the loaders take a path, so each input is written to
// one temp file per process under /tmp (libFuzzer's -jobs/-fork workers are processes of
// their own), removed at exit.
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

namespace hardline::fuzz {

// HARDLINE_FUZZ_VERBOSE=1: say what each input came to (to check seeds and findings).
inline bool verbose() {
  static const bool on = [] {
    const char* v = std::getenv("HARDLINE_FUZZ_VERBOSE");
    return v && *v && *v != '0';
  }();
  return on;
}

inline const std::string& temp_path(const char* extension) {
  static const std::string path = [&] {
    std::string p = "/tmp/hardline-fuzz-" + std::to_string(::getpid()) + extension;
    static std::string at_exit_path;
    at_exit_path = p;
    std::atexit([] { std::remove(at_exit_path.c_str()); });
    return p;
  }();
  return path;
}

// Writes the input to the temp file; aborts if it cannot (a broken harness, not a finding
// in the loader).
inline const std::string& write_temp(const uint8_t* data, size_t size, const char* extension) {
  const std::string& path = temp_path(extension);
  FILE* f = std::fopen(path.c_str(), "wb");
  if (!f || (size && std::fwrite(data, 1, size, f) != size) || std::fclose(f) != 0) {
    std::perror(path.c_str());
    std::abort();
  }
  return path;
}

}  // namespace hardline::fuzz
