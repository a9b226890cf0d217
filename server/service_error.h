#pragma once
// The one translation from what handling a request threw to the protocol's error codes
// (protocol/errors.h), for the HTTP endpoints and the WebSocket sessions alike.
#include <exception>
#include <string>

#include <nlohmann/json.hpp>

#include "protocol/errors.h"

namespace hardline {

struct ServiceError {
  protocol::ErrorCode code = protocol::ErrorCode::Internal;
  std::string message;
  nlohmann::json extra;  // more fields for the error object (least_deadline_ms), or null
};

// `thrown`: a ProtocolError keeps its code; CameraError is invalid_camera; StillsBusy
// overloaded; DeadlineTooShort deadline_too_short with its least workable deadline; any
// other exception internal, with its message.
ServiceError service_error_of(const std::exception_ptr& thrown);

}  // namespace hardline
