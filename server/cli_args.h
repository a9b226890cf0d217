#pragma once
// What the hardline commands (render, lines, serve) share past the parser (cli/args.h):
// running a subcommand, --stats, the camera options and the loader's limits.
#include <set>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "cli/args.h"
#include "scene/load_scene.h"
#include "trace/camera.h"

namespace hardline {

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

}  // namespace hardline
