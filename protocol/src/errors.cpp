#include "protocol/errors.h"

#include <array>

namespace hardline::protocol {

namespace {
struct ErrorInfo {
  ErrorCode code;
  const char* name;
  int close;
  int http;
};
// PROTOCOL.md "Error codes" is this table.
constexpr std::array<ErrorInfo, 22> kErrors{{
    {ErrorCode::MalformedJson, "malformed_json", 4001, 400},
    {ErrorCode::UnknownType, "unknown_type", 4002, 400},
    {ErrorCode::InvalidField, "invalid_field", 4003, 400},
    {ErrorCode::InvalidCamera, "invalid_camera", 4004, 400},
    {ErrorCode::UnexpectedMessage, "unexpected_message", 4005, 400},
    {ErrorCode::UnsupportedVersion, "unsupported_version", 4006, 400},
    {ErrorCode::MessageTooLarge, "message_too_large", 4009, 413},
    {ErrorCode::Unauthorized, "unauthorized", 4010, 401},
    {ErrorCode::InvalidSceneName, "invalid_scene_name", 4011, 400},
    {ErrorCode::UnknownScene, "unknown_scene", 4040, 404},
    {ErrorCode::SceneNotReady, "scene_not_ready", 4041, 409},
    {ErrorCode::SceneExists, "scene_exists", 4042, 409},
    {ErrorCode::LimitExceeded, "limit_exceeded", 4013, 413},
    {ErrorCode::TooManySessions, "too_many_sessions", 4029, 503},
    {ErrorCode::DeadlineTooShort, "deadline_too_short", 4022, 422},
    {ErrorCode::Overloaded, "overloaded", 4030, 429},
    {ErrorCode::Forbidden, "forbidden", 4008, 403},
    {ErrorCode::RateLimited, "rate_limited", 4031, 429},
    {ErrorCode::ShuttingDown, "shutting_down", 1001, 503},
    {ErrorCode::NotFound, "not_found", 4044, 404},
    {ErrorCode::MethodNotAllowed, "method_not_allowed", 4045, 405},
    {ErrorCode::Internal, "internal", 4500, 500},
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

ErrorCode parse_error_code(std::string_view name) {
  for (const auto& e : kErrors)
    if (name == e.name) return e.code;
  throw ProtocolError(ErrorCode::InvalidField, "unknown error code '" + std::string(name) + "'");
}

}  // namespace hardline::protocol
