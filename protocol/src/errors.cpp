#include "protocol/errors.h"

#include <array>

namespace hardline::protocol {

namespace {
struct ErrorInfo {
  ErrorCode code;
  const char* name;
  int close;
  int http;
  bool retry;  // the same request may succeed later, unchanged
};
// PROTOCOL.md "Error codes" is this table.
constexpr std::array<ErrorInfo, 22> kErrors{{
    {ErrorCode::MalformedJson, "malformed_json", 4001, 400, false},
    {ErrorCode::UnknownType, "unknown_type", 4002, 400, false},
    {ErrorCode::InvalidField, "invalid_field", 4003, 400, false},
    {ErrorCode::InvalidCamera, "invalid_camera", 4004, 400, false},
    {ErrorCode::UnexpectedMessage, "unexpected_message", 4005, 400, false},
    {ErrorCode::UnsupportedVersion, "unsupported_version", 4006, 400, false},
    {ErrorCode::MessageTooLarge, "message_too_large", 4009, 413, false},
    {ErrorCode::Unauthorized, "unauthorized", 4010, 401, false},
    {ErrorCode::InvalidSceneName, "invalid_scene_name", 4011, 400, false},
    {ErrorCode::UnknownScene, "unknown_scene", 4040, 404, false},
    {ErrorCode::SceneNotReady, "scene_not_ready", 4041, 409, true},
    {ErrorCode::SceneExists, "scene_exists", 4042, 409, false},
    {ErrorCode::LimitExceeded, "limit_exceeded", 4013, 413, false},
    {ErrorCode::TooManySessions, "too_many_sessions", 4029, 503, true},
    {ErrorCode::DeadlineTooShort, "deadline_too_short", 4022, 422, false},
    {ErrorCode::Overloaded, "overloaded", 4030, 429, true},
    {ErrorCode::Forbidden, "forbidden", 4008, 403, false},
    {ErrorCode::RateLimited, "rate_limited", 4031, 429, true},
    {ErrorCode::ShuttingDown, "shutting_down", 1001, 503, true},
    {ErrorCode::NotFound, "not_found", 4044, 404, false},
    {ErrorCode::MethodNotAllowed, "method_not_allowed", 4045, 405, false},
    {ErrorCode::Internal, "internal", 4500, 500, true},
}};

const ErrorInfo& info(ErrorCode code) {
  for (const auto& e : kErrors)
    if (e.code == code) return e;
  return kErrors.back();
}
}  // namespace

std::string_view error_name(ErrorCode code) { return info(code).name; }
int close_code(ErrorCode code) { return info(code).close; }
int http_status(ErrorCode code) { return info(code).http; }
bool retryable(ErrorCode code) { return info(code).retry; }

ErrorCode parse_error_code(std::string_view name) {
  for (const auto& e : kErrors)
    if (name == e.name) return e.code;
  throw ProtocolError(ErrorCode::InvalidField, "unknown error code '" + std::string(name) + "'");
}

}  // namespace hardline::protocol
