// Inputs the protocol fuzzers (tests/fuzz) found, as unit tests: each must get its error
// code, and nothing may reach undefined behaviour (the fuzz build runs these decoders under
// UBSan; the corpus keeps the same inputs as tests/fuzz/corpus/TARGET/regress-*).
#include <cstdint>
#include <string>

#include <gtest/gtest.h>

#include "protocol/errors.h"
#include "protocol/messages.h"

namespace hp = hardline::protocol;

namespace {

std::string error_of(auto&& fn) {
  try {
    fn();
  } catch (const hp::ProtocolError& e) {
    return std::string(hp::error_name(e.code()));
  }
  return "none";
}

std::string stats_with_frames(const std::string& frames) {
  return R"({"type":"stats","frames":)" + frames +
         R"(,"late":0,"skipped":0,"fps":30,"frame_ms":{"p50":1,"p99":2,"max":3},"traced_share":1,"bytes":0})";
}

std::string welcome_with_width(const std::string& width) {
  return R"({"type":"welcome","protocol":1,"session":3,"scene":"bunny","triangles":10,)"
         R"("bounds":{"lo":[0,0,0],"hi":[1,1,1]},"width":)" +
         width + R"(,"height":480,"fps":30,"deadline_ms":33,)"
                 R"("limits":{"max_width":4096,"max_height":4096,"max_message_bytes":65536,)"
                 R"("min_fps":1,"max_fps":240,"min_deadline_ms":1,"max_deadline_ms":60000}})";
}

std::string settings_with_values(const std::string& v0, const std::string& v1) {
  return R"({"type":"settings","transfer_function":{"points":[[)" + v0 + R"(,0,0,0,0],[)" + v1 + R"(,1,1,1,1]]}})";
}

}  // namespace

// fuzz_server_message: {"type":"stats","frames":66666666666666634567} parsed the count as a
// double and cast it to uint64_t, which is undefined behaviour past 2^64.
TEST(ProtocolFuzzRegress, ServerIntegersOutOfTheirTypeAreInvalidFields) {
  EXPECT_EQ(error_of([] { hp::parse_server_message(R"({"type":"stats","frames":66666666666666634567})"); }),
            "invalid_field");
  EXPECT_EQ(error_of([] { hp::parse_server_message(stats_with_frames("66666666666666634567")); }), "invalid_field");
  EXPECT_EQ(error_of([] { hp::parse_server_message(stats_with_frames("1e300")); }), "invalid_field");
  EXPECT_EQ(error_of([] { hp::parse_server_message(stats_with_frames("18446744073709551616.0")); }), "invalid_field");
  EXPECT_EQ(error_of([] { hp::parse_server_message(stats_with_frames("-1")); }), "invalid_field");
  EXPECT_EQ(error_of([] { hp::parse_server_message(stats_with_frames("2.5")); }), "invalid_field");
  EXPECT_EQ(error_of([] { hp::parse_server_message(stats_with_frames("\"7\"")); }), "invalid_field");
  EXPECT_EQ(error_of([] { hp::parse_server_message(welcome_with_width("4294967296")); }), "invalid_field");
  EXPECT_EQ(error_of([] { hp::parse_server_message(welcome_with_width("3e9")); }), "invalid_field");
}

TEST(ProtocolFuzzRegress, ServerIntegersAtTheEdgesOfTheirTypeStillParse) {
  const auto max = std::get<hp::Stats>(hp::parse_server_message(stats_with_frames("18446744073709551615")));
  EXPECT_EQ(max.frames, UINT64_MAX);
  EXPECT_EQ(hp::parse_server_message(hp::to_json(hp::ServerMessage{max})), hp::ServerMessage{max});
  EXPECT_EQ(std::get<hp::Stats>(hp::parse_server_message(stats_with_frames("12.0"))).frames, 12u);
  EXPECT_EQ(std::get<hp::Welcome>(hp::parse_server_message(welcome_with_width("-2147483648"))).width, INT32_MIN);
  EXPECT_EQ(std::get<hp::Welcome>(hp::parse_server_message(welcome_with_width("2147483647"))).width, INT32_MAX);
}

// fuzz_transfer_function: values strictly increasing as doubles but equal as the floats the
// engine keeps (0 then 1e-50) passed the protocol and failed the session's frame with an
// internal error when the server built its TransferFunction.
TEST(ProtocolFuzzRegress, TransferFunctionValuesMustIncreaseAtSinglePrecision) {
  EXPECT_EQ(error_of([] { hp::parse_client_message(settings_with_values("0", "1e-50")); }), "invalid_field");
  EXPECT_EQ(error_of([] { hp::parse_client_message(settings_with_values("0.5", "0.50000001")); }), "invalid_field");
  // 0.5000001 is the next float but one above 0.5: distinct, accepted.
  EXPECT_EQ(error_of([] { hp::parse_client_message(settings_with_values("0.5", "0.5000001")); }), "none");
  EXPECT_EQ(error_of([] { hp::parse_client_message(settings_with_values("0", "1e-30")); }), "none");
}
