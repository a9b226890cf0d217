#pragma once
// Bearer tokens (PROTOCOL.md "Security"): required on every endpoint but /healthz whenever
// a token is configured, and a token must be configured to listen beyond loopback.
#include <cstddef>
#include <optional>
#include <string>
#include <string_view>

namespace hardline {

constexpr size_t kMinTokenChars = 32;
// The file's first line, surrounding whitespace removed; throws std::runtime_error if the
// file is unreadable or the token is shorter than kMinTokenChars.
std::string load_token_file(const std::string& path);
// Compares in time independent of where the strings differ.
bool token_equal(std::string_view a, std::string_view b);
// "Bearer TOKEN" (the scheme in any case) -> TOKEN; anything else -> nullopt.
std::optional<std::string> bearer_token(std::string_view authorization);

}  // namespace hardline
