// server/request_target: what the endpoints read of a request's target.
#include <gtest/gtest.h>

#include "request_target.h"

namespace hardline {
namespace {

TEST(RequestTarget, PathAndDecodedQuery) {
  const RequestTarget t = split_target("/api/scenes?name=my%20bunny&format=ply&flag&name=x+y");
  EXPECT_EQ(t.path, "/api/scenes");
  EXPECT_EQ(t.query.at("name"), "x y") << "the last of a repeated name, '+' a space";
  EXPECT_EQ(t.query.at("format"), "ply");
  EXPECT_EQ(t.query.at("flag"), "");
  EXPECT_EQ(split_target("/healthz").query.size(), 0u);
}

TEST(RequestTarget, MalformedEscapesStayAsTheyAre) {
  EXPECT_EQ(percent_decode("%41%4a%4B"), "AJK");
  EXPECT_EQ(percent_decode("100%"), "100%");
  EXPECT_EQ(percent_decode("%4"), "%4") << "an escape cut short at the end";
  EXPECT_EQ(percent_decode("%zz%2"), "%zz%2");
  EXPECT_EQ(percent_decode("a%00b"), std::string("a\0b", 3)) << "a NUL decodes; the endpoints check names";
}

}  // namespace
}  // namespace hardline
