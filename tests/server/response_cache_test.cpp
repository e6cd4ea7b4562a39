#include "api/response_cache.hpp"

#include <gtest/gtest.h>

namespace smcsim::server {
namespace {

Response body_of(std::size_t bytes, char fill) {
  Response r;
  r.body.assign(bytes, fill);
  r.set_header("ETag", std::string(1, fill));
  return r;
}

TEST(ResponseCache, ReturnsWhatWasStoredWithItsHeaders) {
  ResponseCache cache(1000);
  EXPECT_EQ(cache.get("a"), nullptr);
  cache.put("a", body_of(10, 'a'));
  const auto hit = cache.get("a");
  ASSERT_NE(hit, nullptr);
  EXPECT_EQ(hit->body, std::string(10, 'a'));
  EXPECT_EQ(hit->header("ETag"), "a");
}

TEST(ResponseCache, EvictsTheLeastRecentlyUsedToStayWithinItsBytes) {
  ResponseCache cache(1000);
  cache.put("a", body_of(240, 'a'));
  cache.put("b", body_of(240, 'b'));
  cache.put("c", body_of(240, 'c'));
  cache.put("d", body_of(240, 'd'));
  ASSERT_NE(cache.get("a"), nullptr);  // a is now the most recent; b the least
  cache.put("e", body_of(240, 'e'));   // 1200 > 1000: b goes
  EXPECT_EQ(cache.get("b"), nullptr);
  EXPECT_NE(cache.get("a"), nullptr);
  EXPECT_NE(cache.get("e"), nullptr);
  EXPECT_LE(cache.bytes(), 1000u);
}

TEST(ResponseCache, DoesNotKeepABodyLargerThanAQuarterOfItsBudget) {
  ResponseCache cache(1000);
  cache.put("big", body_of(251, 'x'));
  EXPECT_EQ(cache.get("big"), nullptr);
  EXPECT_EQ(cache.bytes(), 0u);
}

}  // namespace
}  // namespace smcsim::server
