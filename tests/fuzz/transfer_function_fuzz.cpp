// Fuzzes the two transfer-function parsers on the same JSON text:
// - the engine's parse_transfer_function (trace/transfer_function.h: --transfer-function
//   files), which must end in TransferFunctionError (a std::invalid_argument) on bad input,
//   and must read back what TransferFunction::to_json writes;
// - the protocol's, as a settings message's "transfer_function" (protocol/messages.h),
//   which must end in ProtocolError, and whatever it accepts the engine must accept too:
//   the server turns the points into floats and builds a TransferFunction from them
//   (server/frame_renderer.cpp to_transfer_function, repeated here), so a function the
//   protocol passes and the engine refuses fails a session's frame, not its message.
// Anything else thrown, and any sanitizer report, is a finding.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "protocol/messages.h"
#include "trace/transfer_function.h"

namespace hp = hardline::protocol;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const hardline::TransferFunction tf = hardline::parse_transfer_function(text);
    const std::string again = tf.to_json();
    try {
      (void)hardline::parse_transfer_function(again);
    } catch (const hardline::TransferFunctionError& e) {
      std::fprintf(stderr, "to_json does not parse back: %s\n  %s\n", e.what(), again.c_str());
      std::abort();
    }
  } catch (const hardline::TransferFunctionError&) {
  }

  hp::SettingsUpdate settings;
  try {
    const hp::ClientMessage m = hp::parse_client_message("{\"type\":\"settings\",\"transfer_function\":" + text + "}");
    settings = std::get<hp::SettingsUpdate>(m);
  } catch (const hp::ProtocolError&) {
    return 0;
  }
  if (!settings.settings.transfer_function) std::abort();  // the field was there
  const hp::TransferFunctionSpec& spec = *settings.settings.transfer_function;
  try {
    if (spec.preset) {
      (void)hardline::transfer_function_preset(*spec.preset);
    } else {
      std::vector<hardline::TfPoint> points;
      for (const auto& p : spec.points)
        points.push_back(hardline::TfPoint{float(p[0]), glm::vec3(float(p[1]), float(p[2]), float(p[3])), float(p[4])});
      (void)hardline::TransferFunction(std::move(points), spec.name);
    }
  } catch (const hardline::TransferFunctionError& e) {
    std::fprintf(stderr, "the protocol accepts a transfer function the engine refuses: %s\n", e.what());
    std::abort();
  }
  return 0;
}
