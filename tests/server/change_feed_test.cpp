#include "jobs/change_feed.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <optional>
#include <thread>

namespace smcsim::server {
namespace {

using Clock = ChangeFeed::Clock;

// Far enough that a test which reached it has failed (nothing here waits that long when right).
Clock::time_point far() {
  return Clock::now() + std::chrono::seconds(60);
}

TEST(ChangeFeed, ANotifyWakesTheWaiterOfThatId) {
  ChangeFeed feed;
  const ChangeFeed::Watch watch = feed.watch("a");
  const std::uint64_t seen = watch.version();
  std::atomic<bool> woke{false};
  std::thread waiter([&] { woke = watch.wait(seen, far()); });
  feed.notify("b");  // another id: no change of "a"
  EXPECT_EQ(watch.version(), seen);
  feed.notify("a");
  waiter.join();
  EXPECT_TRUE(woke);
  EXPECT_EQ(watch.version(), seen + 1);
}

TEST(ChangeFeed, AChangeBeforeTheWaitIsNotMissed) {
  ChangeFeed feed;
  const ChangeFeed::Watch watch = feed.watch("a");
  const std::uint64_t seen = watch.version();  // read with the state
  feed.notify("a");                           // stored after the read, before the wait
  EXPECT_TRUE(watch.wait(seen, far()));        // returns at once
}

TEST(ChangeFeed, WithoutAChangeTheWaitEndsAtItsDeadline) {
  ChangeFeed feed;
  const ChangeFeed::Watch watch = feed.watch("a");
  EXPECT_FALSE(watch.wait(watch.version(), Clock::now() + std::chrono::milliseconds(1)));
}

TEST(ChangeFeed, CloseWakesEveryWaiterAndLaterWaitsReturnAtOnce) {
  ChangeFeed feed;
  const ChangeFeed::Watch a = feed.watch("a");
  const ChangeFeed::Watch b = feed.watch("b");
  std::thread wa([&] { EXPECT_TRUE(a.wait(a.version(), far())); });
  std::thread wb([&] { EXPECT_TRUE(b.wait(b.version(), far())); });
  feed.close();
  wa.join();
  wb.join();
  EXPECT_TRUE(feed.closed());
  const ChangeFeed::Watch late = feed.watch("c");
  EXPECT_TRUE(late.wait(late.version(), far()));
}

TEST(ChangeFeed, WatchesOfOneIdShareItsVersionUntilTheLastEnds) {
  ChangeFeed feed;
  std::optional<ChangeFeed::Watch> first = feed.watch("a");
  const ChangeFeed::Watch second = feed.watch("a");
  feed.notify("a");
  EXPECT_EQ(first->version(), 1u);
  EXPECT_EQ(second.version(), 1u);
  first.reset();
  feed.notify("a");  // still watched by `second`
  EXPECT_EQ(second.version(), 2u);
}

TEST(Slots, GivesAtMostItsLimitAndTakesThemBack) {
  Slots slots(2);
  std::optional<Slots::Slot> a = slots.take();
  std::optional<Slots::Slot> b = slots.take();
  ASSERT_TRUE(a && b);
  EXPECT_FALSE(slots.take());
  EXPECT_EQ(slots.held(), 2u);
  a.reset();
  EXPECT_EQ(slots.held(), 1u);
  EXPECT_TRUE(slots.take());  // taken and given back at once
  EXPECT_EQ(slots.held(), 1u);
}

}  // namespace
}  // namespace smcsim::server
