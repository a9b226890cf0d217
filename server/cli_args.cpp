#include "cli_args.h"

#include "scene/volume_reader.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>

namespace hardline {

int run_subcommand(const char* name, int argc, char** argv, const char* usage, const std::set<std::string>& options,
                   const std::set<std::string>& flags, int (*body)(const CliArgs&)) {
  try {
    for (int i = 1; i < argc; ++i)
      if (std::string(argv[i]) == "--help" || std::string(argv[i]) == "-h") {
        std::fputs(usage, stdout);
        return 0;
      }
    return body(CliArgs(argc, argv, 1, options, flags));
  } catch (const UsageError& e) {
    std::fprintf(stderr, "hardline %s: %s\n(see hardline %s --help)\n", name, e.what(), name);
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "hardline %s: error: %s\n", name, e.what());
    return 1;
  }
}

void write_stats(const CliArgs& args, const nlohmann::json& stats) {
  auto path = args.get("stats");
  if (!path) return;
  if (*path == "-") {
    std::printf("%s\n", stats.dump(2).c_str());
    return;
  }
  std::ofstream f(*path);
  if (!f) throw std::runtime_error("cannot write stats to " + *path);
  f << stats.dump(2) << "\n";
}

Orbit parse_orbit(const std::string& text) {
  const auto v = parse_numbers(text, 3, "--orbit AZ,EL,DIST");
  return Orbit{float(v[0]), float(v[1]), float(v[2])};
}

Camera parse_camera(const std::string& text) {
  const auto v = parse_numbers(text, 10, "--camera EX,EY,EZ,TX,TY,TZ,UX,UY,UZ,FOV");
  Camera c;
  c.eye = {float(v[0]), float(v[1]), float(v[2])};
  c.target = {float(v[3]), float(v[4]), float(v[5])};
  c.up = {float(v[6]), float(v[7]), float(v[8])};
  c.vfov_deg = float(v[9]);
  return c;
}

Camera camera_from_args(const CliArgs& args, const Bounds& bounds) {
  if (auto c = args.get("camera")) return parse_camera(*c);
  const float fov = float(args.get_double("fov", 40.0, 1.0, 179.0));
  return orbit_camera(bounds, parse_orbit(args.get_or("orbit", "30,20,2.5")), fov);
}

const std::set<std::string> kLoadLimitOptions = {"max-triangles", "max-vertices", "max-texture-pixels", "max-voxels"};

const char* const kLoadLimitUsage =
    "  --max-triangles N           refuse scenes with more triangles, instances and polygon\n"
    "                              fans counted (default 50000000)\n"
    "  --max-vertices N            refuse scenes with more vertices (default 50000000)\n"
    "  --max-texture-pixels N      refuse scenes whose textures hold more pixels together\n"
    "                              (default 67108864)\n"
    "  --max-voxels N              refuse volumes whose active box holds more voxels\n"
    "                              (default 268435456)\n";

LoadOptions load_limits_from_args(const CliArgs& args) {
  LoadOptions o;
  const auto limit = [&](const char* name, size_t fallback) {
    return size_t(args.get_double(name, double(fallback), 1, 4e9));
  };
  o.max_triangles = limit("max-triangles", o.max_triangles);
  o.max_vertices = limit("max-vertices", o.max_vertices);
  o.max_texture_pixels = limit("max-texture-pixels", o.max_texture_pixels);
  o.max_voxels = limit("max-voxels", o.max_voxels);
  o.volume_reader = sibling_program("hardline-vdb-reader");  // .vdb files: in a process of their own
  return o;
}

}  // namespace hardline
