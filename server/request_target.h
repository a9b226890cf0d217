#pragma once
// An HTTP request target as the endpoints read it: the path, and the query's percent-decoded
// parameters ('+' a space; a malformed escape kept as it is; the last of a repeated name).
#include <map>
#include <string>
#include <string_view>

namespace hardline {

struct RequestTarget {
  std::string path;
  std::map<std::string, std::string> query;
};

std::string percent_decode(std::string_view s);
RequestTarget split_target(std::string_view target);

}  // namespace hardline
