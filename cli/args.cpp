#include "cli/args.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <sstream>

#include <CLI/CLI.hpp>

namespace hardline {

CliArgs::CliArgs(int argc, const char* const* argv, int first, const std::set<std::string>& options,
                 const std::set<std::string>& flags, const std::map<std::string, std::string>& aliases) {
  CLI::App app;
  app.set_help_flag();     // each program prints its own usage for --help, before parsing
  app.allow_extras(true);  // what is left is refused below, in this parser's words
  std::map<std::string, std::string> values;
  for (const std::string& name : options) {
    std::string spelling = "--" + name;
    for (const auto& [alias, target] : aliases)
      if (target == name) spelling = alias + "," + spelling;
    app.add_option(spelling, values[name])->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
  }
  for (const std::string& name : flags) app.add_flag("--" + name);
  std::vector<std::string> args;
  for (int i = argc - 1; i >= first; --i) args.emplace_back(argv[i]);  // CLI11 takes them last first
  try {
    app.parse(args);
  } catch (const CLI::ParseError& e) {
    throw UsageError(e.what());  // a value missing, a value given to a flag
  }
  for (const std::string& extra : app.remaining()) {
    if (extra.rfind("-", 0) == 0) throw UsageError("unknown option " + extra.substr(0, extra.find('=')) + " (see --help)");
    throw UsageError("unexpected argument '" + extra + "' (options start with --)");
  }
  for (const std::string& name : options)
    if (app.count("--" + name)) values_[name] = values[name];
  for (const std::string& name : flags)
    if (app.count("--" + name)) flags_.insert(name);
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

std::string CliArgs::required(const std::string& name) const {
  auto v = get(name);
  if (!v) throw UsageError("--" + name + " is required");
  return *v;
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

int CliArgs::get_int(const std::string& name, int fallback) const {
  return get_int(name, fallback, std::numeric_limits<int>::min(), std::numeric_limits<int>::max());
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

}  // namespace hardline
