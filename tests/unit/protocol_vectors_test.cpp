// The golden vectors of protocol/vectors (PROTOCOL.md) through the C++ codec: every valid
// message parses to its expected value and round-trips; every invalid one gets its code.
#include <fstream>
#include <set>
#include <iterator>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "protocol/errors.h"
#include "protocol/frame.h"
#include "protocol/messages.h"

namespace hp = hardline::protocol;
using nlohmann::json;

namespace {

std::string vectors_dir() { return HARDLINE_PROTOCOL_VECTORS; }

json load_vectors() {
  std::ifstream f(vectors_dir() + "/vectors.json");
  EXPECT_TRUE(f.good()) << "cannot open " << vectors_dir() << "/vectors.json";
  return json::parse(f);
}

std::vector<uint8_t> read_bin(const std::string& name) {
  std::ifstream f(vectors_dir() + "/" + name, std::ios::binary);
  EXPECT_TRUE(f.good()) << name;
  return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}

std::string error_of(auto&& fn) {
  try {
    fn();
  } catch (const hp::ProtocolError& e) {
    return std::string(hp::error_name(e.code()));
  }
  return "ok";
}

}  // namespace

TEST(ProtocolVectors, FrameHeadersDecodeAndReencodeBitExact) {
  const json v = load_vectors();
  ASSERT_GE(v["frames"].size(), 3u);
  for (const json& c : v["frames"]) {
    SCOPED_TRACE(c["name"].get<std::string>());
    const auto bytes = read_bin(c["file"]);
    const hp::FrameHeader h = hp::decode_frame_header(bytes.data(), bytes.size());
    const json& e = c["header"];
    EXPECT_EQ(h.frame_id, e["frame_id"].get<uint64_t>());
    EXPECT_EQ(h.camera_seq, e["camera_seq"].get<uint64_t>());
    EXPECT_EQ(h.width, e["width"].get<uint32_t>());
    EXPECT_EQ(h.height, e["height"].get<uint32_t>());
    EXPECT_EQ(h.payload_size, e["payload_size"].get<uint32_t>());
    EXPECT_EQ(hp::to_string(h.encoding), e["encoding"].get<std::string>());
    EXPECT_EQ(h.flags, e["flags"].get<int>());
    EXPECT_EQ(h.frame_ms, e["frame_ms"].get<float>());
    EXPECT_EQ(h.trace_ms, e["trace_ms"].get<float>());
    EXPECT_EQ(h.encode_ms, e["encode_ms"].get<float>());
    EXPECT_EQ(h.deadline_ms, e["deadline_ms"].get<float>());
    EXPECT_EQ(h.traced_share, e["traced_share"].get<float>());
    EXPECT_EQ(h.pass, e["pass"].get<uint32_t>());
    // Payload and the whole message re-encode to the same bytes.
    std::vector<uint8_t> payload(bytes.begin() + hp::kFrameHeaderSize, bytes.end());
    std::string hex;
    for (uint8_t b : payload) {
      const char* d = "0123456789abcdef";
      hex += d[b >> 4];
      hex += d[b & 15];
    }
    EXPECT_EQ(hex, c["payload_hex"].get<std::string>());
    EXPECT_EQ(hp::encode_frame(h, payload.data(), payload.size()), bytes);
  }
}

TEST(ProtocolVectors, InvalidFramesAreRefusedWithTheirCode) {
  const json v = load_vectors();
  ASSERT_GE(v["invalid_frames"].size(), 5u);
  for (const json& c : v["invalid_frames"]) {
    SCOPED_TRACE(c["name"].get<std::string>());
    const auto bytes = read_bin(c["file"]);
    EXPECT_EQ(error_of([&] { hp::decode_frame_header(bytes.data(), bytes.size()); }), c["error"].get<std::string>());
  }
}

TEST(ProtocolVectors, ClientMessagesParseToTheirExpectedValueAndRoundTrip) {
  const json v = load_vectors();
  for (const json& c : v["client_messages"]) {
    SCOPED_TRACE(c["name"].get<std::string>());
    const hp::ClientMessage m = hp::parse_client_message(c["text"].get<std::string>());
    const std::string out = hp::to_json(m);
    EXPECT_EQ(json::parse(out), c["expect"]) << out;
    EXPECT_EQ(hp::parse_client_message(out), m);
  }
}

TEST(ProtocolVectors, InvalidClientMessagesGetTheirErrorCode) {
  const json v = load_vectors();
  ASSERT_GE(v["client_errors"].size(), 20u);
  for (const json& c : v["client_errors"]) {
    SCOPED_TRACE(c["name"].get<std::string>());
    EXPECT_EQ(error_of([&] { hp::parse_client_message(c["text"].get<std::string>()); }), c["error"].get<std::string>());
  }
}

TEST(ProtocolVectors, ServerMessagesRoundTrip) {
  const json v = load_vectors();
  for (const json& c : v["server_messages"]) {
    SCOPED_TRACE(c["name"].get<std::string>());
    const hp::ServerMessage m = hp::parse_server_message(c["text"].get<std::string>());
    const std::string out = hp::to_json(m);
    EXPECT_EQ(json::parse(out), c["expect"]) << out;
    EXPECT_EQ(hp::parse_server_message(out), m);
  }
}

TEST(ProtocolVectors, RenderRequestsParseAndRoundTrip) {
  const json v = load_vectors();
  for (const json& c : v["render_requests"]) {
    SCOPED_TRACE(c["name"].get<std::string>());
    const hp::RenderRequest r = hp::parse_render_request(c["text"].get<std::string>());
    const std::string out = hp::to_json(r);
    EXPECT_EQ(json::parse(out), c["expect"]) << out;
    EXPECT_EQ(hp::parse_render_request(out), r);
  }
  for (const json& c : v["render_errors"]) {
    SCOPED_TRACE(c["name"].get<std::string>());
    EXPECT_EQ(error_of([&] { hp::parse_render_request(c["text"].get<std::string>()); }), c["error"].get<std::string>());
  }
}

// PROTOCOL.md's error table (through the vectors): every code's name, close code, HTTP status
// and whether a retry may cure it.
TEST(ProtocolVectors, ErrorCodesAreThoseOfTheProtocolsTable) {
  const json v = load_vectors();
  ASSERT_GE(v["error_codes"].size(), 20u);
  for (const json& e : v["error_codes"]) {
    const std::string name = e["name"].get<std::string>();
    const hp::ErrorCode code = hp::parse_error_code(name);
    EXPECT_EQ(hp::error_name(code), name);
    EXPECT_EQ(hp::close_code(code), e["close_code"].get<int>()) << name;
    EXPECT_EQ(hp::http_status(code), e["http_status"].get<int>()) << name;
    EXPECT_EQ(hp::retryable(code), e["retry"].get<bool>()) << name;
  }
}

TEST(ProtocolVectors, OversizedMessageIsRefusedBeforeParsing) {
  const json v = load_vectors();
  const size_t limit = v["oversized_message"]["limit"].get<size_t>();
  std::string text = R"({"type":"hello","scene":"bunny"})";
  const std::string at_limit = text + std::string(limit - text.size(), ' ');
  EXPECT_EQ(error_of([&] { hp::parse_client_message(at_limit); }), "ok");
  EXPECT_EQ(error_of([&] { hp::parse_client_message(at_limit + " "); }), v["oversized_message"]["error"]);
}

// 30 000 nested arrays fit the size limit; they are refused as they are parsed, before an
// error path could recurse through them.
TEST(ProtocolCodec, DeepNestingIsRefusedWhileParsing) {
  const std::string deep = R"({"type":"camera","seq":1,"camera":)" + std::string(30000, '[') + std::string(30000, ']') + "}";
  EXPECT_EQ(error_of([&] { hp::parse_client_message(deep); }), "malformed_json");
  const std::string shallow = R"({"type":"camera","seq":1,"camera":{"orbit":{"azimuth":[[[[1]]]]}}})";
  EXPECT_EQ(error_of([&] { hp::parse_client_message(shallow); }), "invalid_camera");
}

TEST(ProtocolCodec, ErrorCodesHaveDistinctNamesAndCloseCodes) {
  std::set<std::string> names;
  std::set<int> closes;
  for (int i = 0; i <= int(hp::ErrorCode::Internal); ++i) {
    const auto code = hp::ErrorCode(i);
    EXPECT_TRUE(names.insert(std::string(hp::error_name(code))).second) << hp::error_name(code);
    EXPECT_TRUE(closes.insert(hp::close_code(code)).second) << hp::error_name(code);
    EXPECT_EQ(hp::parse_error_code(hp::error_name(code)), code);
    const int c = hp::close_code(code);
    EXPECT_TRUE(c == 1001 || (c >= 4000 && c <= 4999)) << c;
  }
}

TEST(ProtocolCodec, SceneNamesRefusePaths) {
  for (const char* ok : {"bunny", "stanford_bunny", "a.b-c_1", "builtin:default"}) EXPECT_TRUE(hp::valid_scene_name(ok)) << ok;
  for (const char* bad : {"", "..", "../x", "a/b", "a\\b", ".hidden", "a..b", "builtin:", "with space", "/etc/passwd",
                          "x%2f"})
    EXPECT_FALSE(hp::valid_scene_name(bad)) << bad;
  EXPECT_FALSE(hp::valid_scene_name(std::string("a\0b", 3)));
  EXPECT_FALSE(hp::valid_scene_name(std::string(65, 'a')));
}
