// Fuzzes the decoders of what a client sends (protocol/messages.h): parse_client_message
// (WebSocket text messages) and parse_render_request (the POST /api/render body). Bad input
// must end in ProtocolError; anything else thrown, and any sanitizer report, is a finding.
// What parses must survive the round trip the header promises: parse(to_json(m)) == m.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <string>
#include <string_view>

#include "protocol/messages.h"

namespace hp = hardline::protocol;

namespace {

[[noreturn]] void fail(const char* what, const std::string& json) {
  std::fprintf(stderr, "round trip failed: %s\n  to_json: %s\n", what, json.c_str());
  std::abort();
}

// to_json may write a longer text than it read (1e2 -> 100.0): the re-parse has no size cap.
hp::Limits unbounded(hp::Limits limits) {
  limits.max_message_bytes = std::numeric_limits<size_t>::max();
  return limits;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  const hp::Limits limits;
  try {
    const hp::ClientMessage m = hp::parse_client_message(text, limits);
    const std::string j = hp::to_json(m);
    try {
      if (!(hp::parse_client_message(j, unbounded(limits)) == m)) fail("client message differs", j);
    } catch (const hp::ProtocolError& e) {
      fail(e.what(), j);
    }
  } catch (const hp::ProtocolError&) {
  }
  try {
    const hp::RenderRequest r = hp::parse_render_request(text, limits);
    const std::string j = hp::to_json(r);
    try {
      if (!(hp::parse_render_request(j, unbounded(limits)) == r)) fail("render request differs", j);
    } catch (const hp::ProtocolError& e) {
      fail(e.what(), j);
    }
  } catch (const hp::ProtocolError&) {
  }
  return 0;
}
