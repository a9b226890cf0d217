// Fuzzes parse_server_message (protocol/messages.h), what the CLI client and the load-test
// harness decode from a server. Bad input must end in ProtocolError; anything else thrown,
// and any sanitizer report, is a finding. What parses must round-trip through to_json.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>

#include "protocol/messages.h"

namespace hp = hardline::protocol;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    const hp::ServerMessage m = hp::parse_server_message(text);
    const std::string j = hp::to_json(m);
    bool same = false;
    try {
      same = hp::parse_server_message(j) == m;
    } catch (const hp::ProtocolError& e) {
      std::fprintf(stderr, "re-parse: %s\n", e.what());
    }
    if (!same) {
      std::fprintf(stderr, "round trip failed\n  to_json: %s\n", j.c_str());
      std::abort();
    }
  } catch (const hp::ProtocolError&) {
  }
  return 0;
}
