// The one percentile of every report (protocol/percentile.h): the server's stats message and
// the load harness used to disagree on p99 (nearest rank against interpolation).
#include <gtest/gtest.h>

#include "protocol/percentile.h"

namespace hardline {
namespace {

using protocol::percentile;

TEST(Percentile, InterpolatesBetweenTheTwoClosestRanks) {
  const std::vector<double> v = {4.0, 1.0, 3.0, 2.0};  // any order
  EXPECT_DOUBLE_EQ(percentile(v, 0.0), 1.0);
  EXPECT_DOUBLE_EQ(percentile(v, 0.5), 2.5);
  EXPECT_DOUBLE_EQ(percentile(v, 1.0), 4.0);
  EXPECT_DOUBLE_EQ(percentile(v, 0.99), 3.97);
  EXPECT_DOUBLE_EQ(percentile({7.0}, 0.99), 7.0);
  EXPECT_DOUBLE_EQ(percentile({}, 0.5), 0.0);
  EXPECT_DOUBLE_EQ(percentile(v, 2.0), 4.0) << "q past 1 is the largest value";
}

}  // namespace
}  // namespace hardline
