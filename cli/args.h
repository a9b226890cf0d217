#pragma once
// Command-line options for every hardline program (hardline, hardline-client, hardline-bench):
// `--name VALUE` (or `--name=VALUE`) and `--flag`, tokenised by CLI11, with typed,
// range-checked getters. Every mistake is a UsageError naming the option and what was wanted.
#include <map>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

namespace hardline {

class UsageError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

class CliArgs {
 public:
  // Parses argv[first, argc): each of `options` takes one value (the last given counts),
  // each of `flags` none; `aliases` maps other spellings ("-o") to an option's name.
  // Anything else is a UsageError.
  CliArgs(int argc, const char* const* argv, int first, const std::set<std::string>& options,
          const std::set<std::string>& flags = {}, const std::map<std::string, std::string>& aliases = {});

  bool has(const std::string& name) const;
  std::optional<std::string> get(const std::string& name) const;
  std::string get_or(const std::string& name, const std::string& fallback) const;
  std::string required(const std::string& name) const;  // UsageError when absent
  int get_int(const std::string& name, int fallback, int min, int max) const;
  int get_int(const std::string& name, int fallback) const;  // any int
  double get_double(const std::string& name, double fallback, double min, double max) const;

 private:
  std::map<std::string, std::string> values_;
  std::set<std::string> flags_;
};

// Comma-separated finite numbers, exactly `count` of them; UsageError naming `what` otherwise.
std::vector<double> parse_numbers(const std::string& text, size_t count, const std::string& what);

}  // namespace hardline
