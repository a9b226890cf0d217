// server/still_session_pool.h: warm still sessions kept by look, the least recent evicted.
#include <gtest/gtest.h>

#include "still_session_pool.h"

namespace hardline {
namespace {

struct FakeSession {
  size_t px = 100;
  int id = 0;
  size_t pixels() const { return px; }
};

std::unique_ptr<FakeSession> make(int id, size_t px = 100) { return std::make_unique<FakeSession>(FakeSession{px, id}); }

TEST(StillSessionPool, KeepsUpToItsCountAKeyAndGivesThemBack) {
  StillSessionPool<FakeSession> pool(2, 10'000);
  EXPECT_EQ(pool.take("a"), nullptr);
  EXPECT_TRUE(pool.give_back("a", make(1)));
  EXPECT_TRUE(pool.give_back("a", make(2)));
  EXPECT_FALSE(pool.give_back("a", make(3))) << "two a key";
  EXPECT_EQ(pool.take("a")->id, 2);
  EXPECT_EQ(pool.take("a")->id, 1);
  EXPECT_EQ(pool.take("a"), nullptr);
}

// Past the pixel cap the key used least recently gives up an idle session; the one being
// given back is kept (it was dropped before, leaving its look to cold sessions for good).
TEST(StillSessionPool, PastItsPixelsTheLeastRecentKeyMakesRoom) {
  StillSessionPool<FakeSession> pool(4, 300);
  EXPECT_TRUE(pool.give_back("old", make(1)));
  EXPECT_TRUE(pool.give_back("mid", make(2)));
  EXPECT_TRUE(pool.give_back("new", make(3)));
  EXPECT_FALSE(pool.has_room_for(1, 100));
  EXPECT_TRUE(pool.give_back("mid", make(4)));  // evicts old's, the least recent
  EXPECT_EQ(pool.idle("old"), 0u);
  EXPECT_EQ(pool.idle("mid"), 2u);
  EXPECT_NE(pool.take("new"), nullptr);  // "new" is now the most recent
  EXPECT_TRUE(pool.give_back("new", make(5)));
  EXPECT_TRUE(pool.give_back("other", make(6)));  // evicts one of mid's (least recent now)
  EXPECT_EQ(pool.idle("mid"), 1u);
  EXPECT_EQ(pool.idle("new"), 1u);
  EXPECT_FALSE(pool.give_back("huge", make(7, 1000))) << "nothing to evict makes room for it";
}

}  // namespace
}  // namespace hardline
