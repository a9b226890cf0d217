#include "auth.h"

#include <algorithm>
#include <cctype>
#include <fstream>
#include <stdexcept>

namespace hardline {

std::string load_token_file(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw std::runtime_error("--token-file " + path + ": cannot read");
  std::string line;
  std::getline(f, line);
  const auto b = line.find_first_not_of(" \t\r\n");
  const auto e = line.find_last_not_of(" \t\r\n");
  const std::string token = b == std::string::npos ? "" : line.substr(b, e - b + 1);
  // 32 characters: 128 bits as hex, more as base64 (openssl rand -hex 16 makes one).
  if (token.size() < kMinTokenChars)
    throw std::runtime_error("--token-file " + path + ": the token needs at least " + std::to_string(kMinTokenChars) +
                             " characters (128 bits, e.g. openssl rand -hex 16)");
  return token;
}

bool token_equal(std::string_view a, std::string_view b) {
  unsigned char diff = a.size() == b.size() ? 0 : 1;
  const size_t n = std::max(a.size(), b.size());
  for (size_t i = 0; i < n; ++i) {
    const unsigned char x = i < a.size() ? static_cast<unsigned char>(a[i]) : 0;
    const unsigned char y = i < b.size() ? static_cast<unsigned char>(b[i]) : 0;
    diff |= static_cast<unsigned char>(x ^ y);
  }
  return diff == 0;
}

std::optional<std::string> bearer_token(std::string_view h) {
  constexpr std::string_view prefix = "bearer ";  // the scheme is case-insensitive (RFC 9110)
  if (h.size() <= prefix.size()) return std::nullopt;
  for (size_t i = 0; i < prefix.size(); ++i)
    if (std::tolower(static_cast<unsigned char>(h[i])) != prefix[i]) return std::nullopt;
  h.remove_prefix(prefix.size());
  while (!h.empty() && h.front() == ' ') h.remove_prefix(1);
  while (!h.empty() && (h.back() == ' ' || h.back() == '\r')) h.remove_suffix(1);
  if (h.empty()) return std::nullopt;
  return std::string(h);
}

}  // namespace hardline
