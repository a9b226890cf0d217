#pragma once
// The binary frame message (PROTOCOL.md "Frame messages"): a fixed 64-byte little-endian
// header followed by the encoded image (JPEG or PNG).
#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace hardline::protocol {

inline constexpr size_t kFrameHeaderSize = 64;
inline constexpr std::array<uint8_t, 4> kFrameMagic{{'H', 'L', 'F', 'R'}};

enum class Encoding : uint8_t { Jpeg = 1, Png = 2 };

// Bits of FrameHeader::flags.
enum FrameFlag : uint8_t {
  kFlagRefine = 1,     // a refinement pass of a still camera
  kFlagConverged = 2,  // full quality: no further frame until something changes
  kFlagLate = 4,       // the server's frame time exceeded the deadline
};

struct FrameHeader {
  uint16_t version = 1;
  uint64_t frame_id = 0;    // per session, from 1
  uint64_t camera_seq = 0;  // seq of the last camera update this frame shows (0: the hello camera)
  uint32_t width = 0;
  uint32_t height = 0;
  uint32_t payload_size = 0;
  Encoding encoding = Encoding::Jpeg;
  uint8_t flags = 0;
  float frame_ms = 0;      // server: frame start to bytes handed to the socket
  float trace_ms = 0;      // of which tracing
  float encode_ms = 0;     // of which display transform + encoding
  float deadline_ms = 0;   // the session's deadline (0: none)
  float traced_share = 0;  // traced pixels / all pixels, 0..1
  uint32_t pass = 0;       // refinement pass since the camera last changed (0: first)

  bool operator==(const FrameHeader&) const = default;
};

// Writes the 64 header bytes. Throws ProtocolError(InvalidField) for an unknown encoding.
std::array<uint8_t, kFrameHeaderSize> encode_frame_header(const FrameHeader& header);
// Reads and checks a header: size, magic, version, header size, encoding. `size` is the
// whole message; payload_size must equal size - 64. Throws ProtocolError.
FrameHeader decode_frame_header(const uint8_t* data, size_t size);
// Header + payload as one message; sets header.payload_size from the payload.
std::vector<uint8_t> encode_frame(FrameHeader header, const uint8_t* payload, size_t payload_size);

}  // namespace hardline::protocol
