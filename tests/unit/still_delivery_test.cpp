// What a still's answer needs after its frame (StillDelivery): the recent slow writes per
// encoding, decayed, over a floor for the way in, and never a stalled client's hour.
#include <gtest/gtest.h>

#include "still_delivery.h"

namespace hardline {
namespace {

TEST(StillDelivery, KeepsTheRecentSlowAnswerPerEncodingAndForgetsItSlowly) {
  StillDelivery d;
  const double floor_ms = double(StillDelivery::kFloorNs) / 1e6;
  EXPECT_DOUBLE_EQ(d.reserve_ms(false), floor_ms) << "nothing sent yet: the way in alone";
  d.record(true, 2'000'000);  // a PNG took 2 ms to leave
  EXPECT_DOUBLE_EQ(d.reserve_ms(true), floor_ms + 2.0);
  EXPECT_DOUBLE_EQ(d.reserve_ms(false), floor_ms) << "a PNG's bytes say nothing of a JPEG's";
  d.record(true, 500'000);
  EXPECT_DOUBLE_EQ(d.reserve_ms(true), floor_ms + 2.0 * StillDelivery::kDecay);
  for (int i = 0; i < 500; ++i) d.record(true, 500'000);
  EXPECT_NEAR(d.reserve_ms(true), floor_ms + 0.5, 1e-9) << "a slow answer is forgotten within a few hundred";
  d.record(false, int64_t(3600) * 1'000'000'000);  // a client that stopped reading for an hour
  EXPECT_DOUBLE_EQ(d.reserve_ms(false), floor_ms + double(StillDelivery::kMaxNs) / 1e6);
}

}  // namespace
}  // namespace hardline
