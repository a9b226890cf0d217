// ClientLimits (server/client_limits.h) with an injected clock: connections per address, the
// wrong-token lockout and its window, and a table that stays bounded whatever the addresses.
#include <string>

#include <gtest/gtest.h>

#include "client_limits.h"

namespace hardline {
namespace {

constexpr int64_t kSecond = 1'000'000'000;

TEST(ClientLimits, AnAddressHoldsAtMostItsConnections) {
  ClientLimits limits({.connections_per_address = 2});
  EXPECT_TRUE(limits.connect("10.0.0.1"));
  EXPECT_TRUE(limits.connect("10.0.0.1"));
  EXPECT_FALSE(limits.connect("10.0.0.1"));
  EXPECT_TRUE(limits.connect("10.0.0.2")) << "another address has its own share";
  limits.disconnect("10.0.0.1");
  EXPECT_TRUE(limits.connect("10.0.0.1"));
}

TEST(ClientLimits, ZeroMeansNoConnectionLimit) {
  ClientLimits limits({.connections_per_address = 0});
  for (int i = 0; i < 1000; ++i) EXPECT_TRUE(limits.connect("10.0.0.1"));
}

TEST(ClientLimits, WrongTokensLockOutUntilTheWindowEnds) {
  ClientLimits limits({.token_failures = 3, .window_ns = 60 * kSecond});
  const int64_t t0 = 1000 * kSecond;
  for (int i = 0; i < 2; ++i) limits.token_failed("10.0.0.1", t0 + i * kSecond);
  EXPECT_FALSE(limits.lockout_s("10.0.0.1", t0 + 2 * kSecond)) << "two of three: not yet";
  limits.token_failed("10.0.0.1", t0 + 2 * kSecond);
  ASSERT_TRUE(limits.lockout_s("10.0.0.1", t0 + 2 * kSecond));
  EXPECT_EQ(*limits.lockout_s("10.0.0.1", t0 + 2 * kSecond), 58) << "until the window that began at t0 ends";
  EXPECT_EQ(*limits.lockout_s("10.0.0.1", t0 + 59 * kSecond + 1), 1);
  EXPECT_FALSE(limits.lockout_s("10.0.0.2", t0 + 3 * kSecond)) << "only the guessing address";
  EXPECT_FALSE(limits.lockout_s("10.0.0.1", t0 + 60 * kSecond)) << "the window is over";
  limits.token_failed("10.0.0.1", t0 + 61 * kSecond);
  EXPECT_FALSE(limits.lockout_s("10.0.0.1", t0 + 61 * kSecond)) << "a new window counts from one";
}

TEST(ClientLimits, FailuresSpreadOverWindowsNeverLockOut) {
  ClientLimits limits({.token_failures = 3, .window_ns = 10 * kSecond});
  for (int i = 0; i < 30; ++i) {
    limits.token_failed("10.0.0.1", i * 6 * kSecond);  // two per window
    EXPECT_FALSE(limits.lockout_s("10.0.0.1", i * 6 * kSecond)) << i;
  }
}

TEST(ClientLimits, TheTableStaysBoundedWhateverTheAddresses) {
  ClientLimits limits({.token_failures = 1, .window_ns = 60 * kSecond, .max_tracked = 100});
  for (int i = 0; i < 10'000; ++i) limits.token_failed("10.0." + std::to_string(i / 256) + "." + std::to_string(i % 256), i);
  EXPECT_LE(limits.tracked(), 100u);
  EXPECT_TRUE(limits.lockout_s("10.0.39.15", 10'000)) << "the newest are kept";
  for (int i = 0; i < 50; ++i) limits.connect("10.1.0." + std::to_string(i));
  for (int i = 0; i < 50; ++i) limits.disconnect("10.1.0." + std::to_string(i));
  EXPECT_LE(limits.tracked(), 100u) << "an address with no connection and no failure is forgotten";
}

}  // namespace
}  // namespace hardline
