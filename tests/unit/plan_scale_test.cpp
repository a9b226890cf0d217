// Which scale a new view plans at, from what planning at each scale cost.
#include <map>

#include <gtest/gtest.h>

#include "schedule/plan_scale_book.h"

namespace hardline {
namespace {

constexpr double kMs = 1e6;

TEST(PlanScaleBook, NothingMeasuredKeepsTheStartAndAnUnmeasuredScaleIsReckonedFromTheNearest) {
  PlanScaleBook book;
  EXPECT_EQ(choose_plan_scale(book, 0, 2, 50 * kMs), 2);
  EXPECT_EQ(choose_plan_scale(book, 4, 2, 50 * kMs), 4);
  EXPECT_EQ(book.estimate(4), 0.0);
  book.record(8, int64_t(2 * kMs));
  EXPECT_DOUBLE_EQ(book.estimate(8), 2 * kMs);
  EXPECT_DOUBLE_EQ(book.estimate(4), 4 * kMs) << "half the scale, twice the time";
  EXPECT_DOUBLE_EQ(book.estimate(2), 8 * kMs);
}

TEST(PlanScaleBook, APlanOverTheDeadlinesShareGoesCoarserAndACheapOneFiner) {
  PlanScaleBook book;
  book.record(2, int64_t(50 * kMs));  // half of a 100 ms deadline
  EXPECT_EQ(choose_plan_scale(book, 2, 2, 100 * kMs), 4) << "over 35 %: 1/4, reckoned at 25 ms (1/8 at 12.5)";
  book.record(2, int64_t(20 * kMs));
  EXPECT_EQ(choose_plan_scale(book, 2, 2, 50 * kMs), 8) << "1/4 reckoned at 20 %, 1/8 at 10 %: under 12 %";
  PlanScaleBook cheap;
  cheap.record(8, int64_t(1 * kMs));
  EXPECT_EQ(choose_plan_scale(cheap, 8, 2, 50 * kMs), 2) << "1/2 reckoned at 4 ms, under 12 %";
  EXPECT_EQ(choose_plan_scale(cheap, 8, 4, 50 * kMs), 4) << "never finer than the request";
}

// A volume's plan does not halve with each halving of the scale: 8 ms at 1/4 against 2.3 at
// 1/8 (16 % and 4.6 % of 50 ms). Once measured, 1/4 gives way to 1/8, and is tried again
// only after its cost has faded under the fine share (about 30 views).
TEST(PlanScaleBook, AMeasuredCostIsBelievedOverTheGuessAndFadesUntilTriedAgain) {
  PlanScaleBook book;
  book.record(8, int64_t(2.3 * kMs));
  EXPECT_EQ(choose_plan_scale(book, 8, 2, 50 * kMs), 4) << "1/4 reckoned at 4.6 ms: worth a try";
  book.record(4, int64_t(8 * kMs));
  EXPECT_EQ(choose_plan_scale(book, 4, 2, 50 * kMs), 8) << "measured at 16 %, with 1/8 under 12 %";
  int views = 0;
  while (choose_plan_scale(book, 8, 2, 50 * kMs) == 8 && views < 100) {
    book.record(8, int64_t(2.3 * kMs));
    ++views;
  }
  EXPECT_GT(views, 20);
  EXPECT_LT(views, 40);
}

// A retry goes one measured scale at a time, and never finer from a scale over the fine
// share: 640x480 at 30 fps (fine share 4 ms), 1/2 measured at 9.2 ms, 1/4 at 4.9, 1/8 at 1.8.
TEST(PlanScaleBook, ARetryGoesOneMeasuredScaleAtATime) {
  PlanScaleBook book(std::map<int, double>{{2, 9.2 * kMs}, {4, 4.9 * kMs}, {8, 1.8 * kMs}});
  EXPECT_TRUE(book.measured(4));
  EXPECT_FALSE(book.measured(16));
  EXPECT_EQ(choose_plan_scale(book, 8, 2, 33.3 * kMs), 8);
  EXPECT_EQ(choose_plan_scale(book, 2, 2, 33.3 * kMs), 2) << "under 35 %, and 1/4 is not under 12 %";
  PlanScaleBook faded(std::map<int, double>{{2, 3.9 * kMs}, {4, 3.9 * kMs}, {8, 1.8 * kMs}});
  EXPECT_EQ(choose_plan_scale(faded, 8, 2, 33.3 * kMs), 4) << "both faded under 12 %: 1/4 first";
  faded.record(4, int64_t(4.9 * kMs));
  EXPECT_EQ(choose_plan_scale(faded, 4, 2, 33.3 * kMs), 8) << "1/4 over 12 %: not on to 1/2, back to 1/8";
}

}  // namespace
}  // namespace hardline
