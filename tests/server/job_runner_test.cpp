#include "jobs/job_runner.hpp"

#include <gtest/gtest.h>

#include "temp_dir.hpp"

#include <atomic>
#include <optional>
#include <thread>
#include <vector>

#include "jobs/bounds_cache.hpp"
#include "metrics.hpp"
#include "store/sqlite_store.hpp"

namespace smcsim::server {
namespace {

// No worker threads: nothing leaves the queue, so what it admits is exactly countable.
class JobRunnerQueueTest : public ::testing::Test {
 protected:
  void SetUp() override {
    store_.emplace(dir_.file("jobs.db"));
    runner_.emplace(*store_, metrics_, bounds_, 0);
  }

  testing::TempDir dir_;
  Metrics metrics_;
  BoundsCache bounds_;
  std::optional<SqliteStore> store_;
  std::optional<JobRunner> runner_;
};

TEST_F(JobRunnerQueueTest, ReservesUpToTheLimitAndGivesBackADroppedSlot) {
  std::vector<JobRunner::QueueSlot> held;
  for (int i = 0; i < 3; ++i) {
    std::optional<JobRunner::QueueSlot> slot = runner_->reserve(3);
    ASSERT_TRUE(slot.has_value()) << i;
    held.push_back(std::move(*slot));
  }
  EXPECT_FALSE(runner_->reserve(3).has_value());
  held.pop_back();  // a POST that failed after reserving
  EXPECT_TRUE(runner_->reserve(3).has_value());
}

TEST_F(JobRunnerQueueTest, ASubmittedSlotCountsAsAQueuedJob) {
  const std::string id = "job-1";
  store_->insert(id, std::nullopt, "{}", std::nullopt, "2026-12-14T00:00:00Z", std::nullopt);
  std::optional<JobRunner::QueueSlot> slot = runner_->reserve(2);
  ASSERT_TRUE(slot.has_value());
  runner_->submit(std::move(*slot));
  EXPECT_EQ(runner_->queue_depth(), 1u);
  std::optional<JobRunner::QueueSlot> second = runner_->reserve(2);
  EXPECT_TRUE(second.has_value());
  EXPECT_FALSE(runner_->reserve(2).has_value());  // one queued + one held
}

TEST_F(JobRunnerQueueTest, ConcurrentReservationsNeverPassTheLimit) {
  // The old check read the queue depth, then inserted: concurrent POSTs passed it together
  // (a burst went to 1,002 against 1,000).
  constexpr std::size_t kLimit = 50;
  std::atomic<int> admitted{0};
  std::vector<std::thread> posters;
  std::vector<std::vector<JobRunner::QueueSlot>> held(8);
  for (std::size_t t = 0; t < held.size(); ++t) {
    posters.emplace_back([&, t] {
      for (int i = 0; i < 100; ++i) {
        if (std::optional<JobRunner::QueueSlot> slot = runner_->reserve(kLimit)) {
          held[t].push_back(std::move(*slot));
          ++admitted;
        }
      }
    });
  }
  for (std::thread& t : posters) t.join();
  EXPECT_EQ(admitted.load(), static_cast<int>(kLimit));
}

}  // namespace
}  // namespace smcsim::server
