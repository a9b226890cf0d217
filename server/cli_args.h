#pragma once
// Command-line options of the form --name VALUE and --flag, with typed, range-checked
// getters. Every mistake is a UsageError naming the option and what was expected.
#include <map>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "scene/load_scene.h"
#include "trace/camera.h"

namespace hardline {

class UsageError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

class CliArgs {
 public:
  // Parses argv[first..argc); `flags` take no value, `options` take one. Anything else is an error.
  CliArgs(int argc, char** argv, int first, const std::set<std::string>& options, const std::set<std::string>& flags);

  bool has(const std::string& name) const;
  std::optional<std::string> get(const std::string& name) const;
  std::string get_or(const std::string& name, const std::string& fallback) const;
  int get_int(const std::string& name, int fallback, int min, int max) const;
  double get_double(const std::string& name, double fallback, double min, double max) const;

 private:
  std::map<std::string, std::string> values_;
  std::set<std::string> flags_;
};

// Runs the subcommand `name` (render, lines, serve): --help/-h prints `usage`; a UsageError
// exits 2 and any other error exits 1, each with a message naming the command.
int run_subcommand(const char* name, int argc, char** argv, const char* usage, const std::set<std::string>& options,
                   const std::set<std::string>& flags, int (*body)(const CliArgs&));

// Writes `stats` to the file given by --stats ('-' for stdout), if any; throws on an
// unwritable path.
void write_stats(const CliArgs& args, const nlohmann::json& stats);

// "AZ,EL,DIST" in degrees, degrees, multiples of the bounding radius.
Orbit parse_orbit(const std::string& text);
// "EX,EY,EZ,TX,TY,TZ,UX,UY,UZ,FOV".
Camera parse_camera(const std::string& text);
// --camera if given, else --orbit (default 30,20,2.5) around `bounds` with --fov (default 40).
Camera camera_from_args(const CliArgs& args, const Bounds& bounds);
// The loader's limits (--max-triangles, --max-vertices, --max-texture-pixels, --max-voxels),
// shared by every command that loads scenes; kLoadLimitOptions are their names, and
// kLoadLimitUsage their lines for a command's --help.
extern const std::set<std::string> kLoadLimitOptions;
extern const char* const kLoadLimitUsage;
LoadOptions load_limits_from_args(const CliArgs& args);

// Comma-separated finite numbers; throws UsageError naming `what` if count differs.
std::vector<double> parse_numbers(const std::string& text, size_t count, const std::string& what);

}  // namespace hardline
