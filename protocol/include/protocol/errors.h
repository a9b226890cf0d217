#pragma once
// Error codes of the wire protocol (PROTOCOL.md "Error codes"): one table gives each code
// its name on the wire, its WebSocket close code, its HTTP status and whether a retry helps.
#include <stdexcept>
#include <string>
#include <string_view>

namespace hardline::protocol {

inline constexpr int kProtocolVersion = 1;

enum class ErrorCode {
  MalformedJson,       // not JSON, or not a JSON object
  UnknownType,         // "type" missing or not one this version knows
  InvalidField,        // a field has the wrong type or is out of range
  InvalidCamera,       // non-finite values, eye == target, up parallel to the view, bad fov
  UnexpectedMessage,   // e.g. a camera before hello, a second hello, a binary message
  UnsupportedVersion,  // hello.protocol is not this server's version
  MessageTooLarge,     // a message or request body over the limit
  Unauthorized,        // missing or wrong bearer token
  InvalidSceneName,    // a scene name outside [A-Za-z0-9_.-], or a path
  UnknownScene,        // no scene by that name
  SceneNotReady,       // the scene is still loading, or failed to load
  SceneExists,         // an upload under a name already taken
  LimitExceeded,       // resolution, scene count or another cap
  TooManySessions,     // the session cap is reached
  DeadlineTooShort,    // no frame of the view can meet the deadline (the body names the least that can)
  Overloaded,          // too many stills queued; retry after the Retry-After seconds
  Forbidden,           // a Host this server is not reached by, or a foreign browser Origin
  RateLimited,         // too many wrong tokens from the address; retry after the Retry-After seconds
  ShuttingDown,        // the server is stopping
  NotFound,            // no such HTTP endpoint
  MethodNotAllowed,    // the endpoint exists, the method does not
  Internal,            // a bug or an engine failure; the server keeps running
};

// "malformed_json", ... (PROTOCOL.md); unknown names map to Internal in parse_error_code.
std::string_view error_name(ErrorCode code);
ErrorCode parse_error_code(std::string_view name);  // throws ProtocolError(InvalidField)
int close_code(ErrorCode code);                     // WebSocket close code, 1001 or 4000-4999
int http_status(ErrorCode code);                    // 400, 401, 403, 404, 405, 409, 413, 422, 429, 500, 503
// Whether the same request may succeed later, unchanged (PROTOCOL.md's "retry" column): a
// client waits and tries again; otherwise something must change first (scene, token, settings).
bool retryable(ErrorCode code);

class ProtocolError : public std::runtime_error {
 public:
  ProtocolError(ErrorCode code, const std::string& message) : std::runtime_error(message), code_(code) {}
  ErrorCode code() const { return code_; }

 private:
  ErrorCode code_;
};

}  // namespace hardline::protocol
