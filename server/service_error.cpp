#include "service_error.h"

#include "frame_renderer.h"
#include "trace/camera.h"

namespace hardline {

ServiceError service_error_of(const std::exception_ptr& thrown) {
  using protocol::ErrorCode;
  try {
    std::rethrow_exception(thrown);
  } catch (const protocol::ProtocolError& e) {
    return {e.code(), e.what(), nullptr};
  } catch (const CameraError& e) {
    return {ErrorCode::InvalidCamera, e.what(), nullptr};
  } catch (const StillsBusy& e) {
    return {ErrorCode::Overloaded, e.what(), nullptr};
  } catch (const DeadlineTooShort& e) {
    return {ErrorCode::DeadlineTooShort, e.what(), {{"least_deadline_ms", e.least_deadline_ms()}}};
  } catch (const std::exception& e) {
    return {ErrorCode::Internal, e.what(), nullptr};
  } catch (...) {
    return {ErrorCode::Internal, "unknown error", nullptr};
  }
}

}  // namespace hardline
