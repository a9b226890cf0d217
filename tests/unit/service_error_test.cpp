// server/service_error: what each exception a request can end in becomes on the wire.
#include <gtest/gtest.h>

#include "frame_renderer.h"
#include "service_error.h"
#include "trace/camera.h"

namespace hardline {
namespace {

template <class E>
ServiceError of(const E& e) {
  return service_error_of(std::make_exception_ptr(e));
}

TEST(ServiceError, EachKindOfFailureHasItsProtocolCode) {
  using protocol::ErrorCode;
  const ServiceError bad = of(protocol::ProtocolError(ErrorCode::UnknownType, "no type"));
  EXPECT_EQ(bad.code, ErrorCode::UnknownType);
  EXPECT_EQ(bad.message, "no type");
  EXPECT_EQ(of(CameraError("eye == target")).code, ErrorCode::InvalidCamera);
  EXPECT_EQ(of(StillsBusy("full")).code, ErrorCode::Overloaded);
  const ServiceError late = of(DeadlineTooShort(17.4, "needs 17.4 ms"));
  EXPECT_EQ(late.code, ErrorCode::DeadlineTooShort);
  EXPECT_DOUBLE_EQ(late.extra.at("least_deadline_ms").get<double>(), 17.4);
  EXPECT_EQ(of(std::runtime_error("disk")).code, ErrorCode::Internal);
  EXPECT_EQ(of(42).code, ErrorCode::Internal) << "not even an exception";
  EXPECT_TRUE(of(std::runtime_error("disk")).extra.is_null());
}

}  // namespace
}  // namespace hardline
