// Fuzzes decode_frame_header (protocol/frame.h) on whole binary frame messages. A bad
// message must end in ProtocolError; anything else thrown, and any sanitizer report, is a
// finding. A header that decodes must encode to the same 64 bytes, the reserved u16 at
// offset 38 aside (PROTOCOL.md: a decoder does not check it; the encoder writes 0).
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "protocol/errors.h"
#include "protocol/frame.h"

namespace hp = hardline::protocol;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  hp::FrameHeader h;
  try {
    h = hp::decode_frame_header(data, size);
  } catch (const hp::ProtocolError&) {
    return 0;
  }
  const auto bytes = hp::encode_frame_header(h);
  for (size_t i = 0; i < hp::kFrameHeaderSize; ++i) {
    if (i == 38 || i == 39) continue;
    if (bytes[i] != data[i]) {
      std::fprintf(stderr, "frame header byte %zu: decoded then encoded %u, input %u\n", i, unsigned(bytes[i]),
                   unsigned(data[i]));
      std::abort();
    }
  }
  if (h.payload_size != size - hp::kFrameHeaderSize) std::abort();
  return 0;
}
