#include "cli_args.h"

#include "scene/volume_reader.h"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>

namespace hardline {

CliArgs::CliArgs(int argc, char** argv, int first, const std::set<std::string>& options,
                 const std::set<std::string>& flags) {
  for (int i = first; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg.rfind("--", 0) != 0) throw UsageError("unexpected argument '" + arg + "' (options start with --)");
    std::string name = arg.substr(2), value;
    const size_t eq = name.find('=');
    const bool inline_value = eq != std::string::npos;
    if (inline_value) {
      value = name.substr(eq + 1);
      name = name.substr(0, eq);
    }
    if (flags.count(name)) {
      if (inline_value) throw UsageError("--" + name + " takes no value");
      flags_.insert(name);
    } else if (options.count(name)) {
      if (!inline_value) {
        if (i + 1 >= argc) throw UsageError("--" + name + " needs a value");
        value = argv[++i];
      }
      values_[name] = value;
    } else {
      throw UsageError("unknown option --" + name + " (see --help)");
    }
  }
}

bool CliArgs::has(const std::string& name) const { return flags_.count(name) || values_.count(name); }

std::optional<std::string> CliArgs::get(const std::string& name) const {
  auto it = values_.find(name);
  if (it == values_.end()) return std::nullopt;
  return it->second;
}

std::string CliArgs::get_or(const std::string& name, const std::string& fallback) const {
  return get(name).value_or(fallback);
}

double CliArgs::get_double(const std::string& name, double fallback, double min, double max) const {
  auto v = get(name);
  if (!v) return fallback;
  char* end = nullptr;
  errno = 0;
  const double d = std::strtod(v->c_str(), &end);
  if (v->empty() || *end != '\0' || errno == ERANGE || !std::isfinite(d))
    throw UsageError("--" + name + " expects a number, got '" + *v + "'");
  if (d < min || d > max) {
    std::ostringstream os;
    os << "--" << name << " must be in [" << min << ", " << max << "], got " << *v;
    throw UsageError(os.str());
  }
  return d;
}

int CliArgs::get_int(const std::string& name, int fallback, int min, int max) const {
  auto v = get(name);
  if (!v) return fallback;
  char* end = nullptr;
  errno = 0;
  const long n = std::strtol(v->c_str(), &end, 10);
  if (v->empty() || *end != '\0' || errno == ERANGE)
    throw UsageError("--" + name + " expects a whole number, got '" + *v + "'");
  if (n < min || n > max)
    throw UsageError("--" + name + " must be in [" + std::to_string(min) + ", " + std::to_string(max) + "], got " + *v);
  return int(n);
}

std::vector<double> parse_numbers(const std::string& text, size_t count, const std::string& what) {
  std::vector<double> out;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    char* end = nullptr;
    const double d = std::strtod(item.c_str(), &end);
    if (item.empty() || *end != '\0' || !std::isfinite(d))
      throw UsageError(what + ": '" + item + "' is not a finite number");
    out.push_back(d);
  }
  if (out.size() != count)
    throw UsageError(what + ": expected " + std::to_string(count) + " comma-separated numbers, got " +
                     std::to_string(out.size()));
  return out;
}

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
