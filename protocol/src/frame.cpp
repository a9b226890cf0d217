#include "protocol/frame.h"

#include <cstring>
#include <string>

#include "protocol/errors.h"

namespace hardline::protocol {

namespace {
// Explicit little-endian stores and loads: the header is the same bytes on every host.
void put_u16(uint8_t* p, uint16_t v) { p[0] = uint8_t(v); p[1] = uint8_t(v >> 8); }
void put_u32(uint8_t* p, uint32_t v) { for (int i = 0; i < 4; ++i) p[i] = uint8_t(v >> (8 * i)); }
void put_u64(uint8_t* p, uint64_t v) { for (int i = 0; i < 8; ++i) p[i] = uint8_t(v >> (8 * i)); }
void put_f32(uint8_t* p, float f) { uint32_t v; std::memcpy(&v, &f, 4); put_u32(p, v); }
uint16_t get_u16(const uint8_t* p) { return uint16_t(p[0] | (p[1] << 8)); }
uint32_t get_u32(const uint8_t* p) {
  uint32_t v = 0;
  for (int i = 3; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}
uint64_t get_u64(const uint8_t* p) {
  uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}
float get_f32(const uint8_t* p) { uint32_t v = get_u32(p); float f; std::memcpy(&f, &v, 4); return f; }

bool known_encoding(Encoding e) { return e == Encoding::Jpeg || e == Encoding::Png; }
}  // namespace

std::array<uint8_t, kFrameHeaderSize> encode_frame_header(const FrameHeader& h) {
  if (!known_encoding(h.encoding)) throw ProtocolError(ErrorCode::InvalidField, "frame header: unknown encoding");
  std::array<uint8_t, kFrameHeaderSize> b{};
  std::memcpy(&b[0], kFrameMagic.data(), 4);
  put_u16(&b[4], h.version);
  put_u16(&b[6], uint16_t(kFrameHeaderSize));
  put_u64(&b[8], h.frame_id);
  put_u64(&b[16], h.camera_seq);
  put_u32(&b[24], h.width);
  put_u32(&b[28], h.height);
  put_u32(&b[32], h.payload_size);
  b[36] = uint8_t(h.encoding);
  b[37] = h.flags;
  put_u16(&b[38], 0);
  put_f32(&b[40], h.frame_ms);
  put_f32(&b[44], h.trace_ms);
  put_f32(&b[48], h.encode_ms);
  put_f32(&b[52], h.deadline_ms);
  put_f32(&b[56], h.traced_share);
  put_u32(&b[60], h.pass);
  return b;
}

FrameHeader decode_frame_header(const uint8_t* d, size_t size) {
  auto fail = [](const std::string& what) { throw ProtocolError(ErrorCode::InvalidField, "frame header: " + what); };
  if (size < kFrameHeaderSize) fail("message of " + std::to_string(size) + " bytes is shorter than the 64-byte header");
  if (std::memcmp(d, kFrameMagic.data(), 4) != 0) fail("bad magic (expected 'HLFR')");
  FrameHeader h;
  h.version = get_u16(d + 4);
  if (h.version != 1)
    throw ProtocolError(ErrorCode::UnsupportedVersion, "frame header: version " + std::to_string(h.version));
  if (get_u16(d + 6) != kFrameHeaderSize) fail("header size " + std::to_string(get_u16(d + 6)) + ", expected 64");
  h.frame_id = get_u64(d + 8);
  h.camera_seq = get_u64(d + 16);
  h.width = get_u32(d + 24);
  h.height = get_u32(d + 28);
  h.payload_size = get_u32(d + 32);
  h.encoding = Encoding(d[36]);
  if (!known_encoding(h.encoding)) fail("unknown encoding " + std::to_string(int(d[36])));
  h.flags = d[37];
  h.frame_ms = get_f32(d + 40);
  h.trace_ms = get_f32(d + 44);
  h.encode_ms = get_f32(d + 48);
  h.deadline_ms = get_f32(d + 52);
  h.traced_share = get_f32(d + 56);
  h.pass = get_u32(d + 60);
  if (uint64_t(h.payload_size) != uint64_t(size - kFrameHeaderSize))
    fail("payload size " + std::to_string(h.payload_size) + " but " + std::to_string(size - kFrameHeaderSize) +
         " bytes follow the header");
  return h;
}

std::vector<uint8_t> encode_frame(FrameHeader header, const uint8_t* payload, size_t payload_size) {
  if (payload_size > 0xFFFFFFFFu) throw ProtocolError(ErrorCode::LimitExceeded, "frame payload over 4 GiB");
  header.payload_size = uint32_t(payload_size);
  const auto h = encode_frame_header(header);
  std::vector<uint8_t> out;
  out.reserve(kFrameHeaderSize + payload_size);
  out.insert(out.end(), h.begin(), h.end());
  if (payload_size) out.insert(out.end(), payload, payload + payload_size);
  return out;
}

}  // namespace hardline::protocol
