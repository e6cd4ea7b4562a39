#include "store/job_store.hpp"

#include <gtest/gtest.h>

#include "temp_dir.hpp"

#include <algorithm>
#include <filesystem>
#include <set>

#include "smcsim/simulator.hpp"

namespace smcsim::server {
namespace {

class JobStoreTest : public ::testing::Test {
 protected:
  std::string db() const { return dir_.file("jobs.db"); }

  static JobRecord add(JobStore& store, const std::string& id,
                       std::optional<std::string> key = std::nullopt) {
    return store.insert(id, "name-" + id, "{\"spec\":\"" + id + "\"}", key, "2026-12-13T00:00:00Z");
  }

  testing::TempDir dir_;
};

TEST_F(JobStoreTest, MigratesToTheCurrentSchemaVersionOnce) {
  { JobStore store(db()); }
  JobStore reopened(db());  // a second open must not re-run the migration
  Database raw(db());
  Statement v(raw, "PRAGMA user_version");
  ASSERT_TRUE(v.step());
  EXPECT_EQ(v.column_int(0), JobStore::kSchemaVersion);
}

TEST_F(JobStoreTest, RefusesADatabaseFromANewerVersion) {
  { JobStore store(db()); }
  {
    Database raw(db());
    raw.exec("PRAGMA user_version = 99");
  }
  EXPECT_THROW(JobStore{db()}, StoreError);
}

TEST_F(JobStoreTest, InsertThenFindGivesTheQueuedJob) {
  JobStore store(db());
  const JobRecord r = add(store, "a");
  EXPECT_EQ(r.status, kQueued);
  const auto found = store.find("a");
  ASSERT_TRUE(found);
  EXPECT_EQ(found->name, "name-a");
  EXPECT_EQ(found->spec, "{\"spec\":\"a\"}");
  EXPECT_FALSE(store.find("missing"));
}

TEST_F(JobStoreTest, AnIdempotencyKeyReturnsTheJobThatHoldsIt) {
  JobStore store(db());
  add(store, "first", "key-1");
  const JobRecord again = add(store, "second", "key-1");
  EXPECT_EQ(again.id, "first");
  EXPECT_FALSE(store.find("second"));
  EXPECT_EQ(store.find_by_key("key-1")->id, "first");
}

TEST_F(JobStoreTest, ListPagesNewestFirstAndFiltersByStatus) {
  JobStore store(db());
  for (int i = 0; i < 7; ++i) add(store, "j" + std::to_string(i));
  ASSERT_TRUE(store.claim("j3", "t"));
  std::vector<std::string> seen;
  std::optional<std::int64_t> before;
  for (int page = 0; page < 4; ++page) {
    const auto rows = store.list(std::nullopt, 3, before);
    for (const auto& r : rows) seen.push_back(r.id);
    if (rows.size() < 3) break;
    before = rows.back().seq;
  }
  EXPECT_EQ(seen, (std::vector<std::string>{"j6", "j5", "j4", "j3", "j2", "j1", "j0"}));
  const auto running = store.list(std::string(kRunning), 10, std::nullopt);
  ASSERT_EQ(running.size(), 1u);
  EXPECT_EQ(running[0].id, "j3");
}

TEST_F(JobStoreTest, AJobIsClaimedOrCanceledNeverBoth) {
  JobStore store(db());
  add(store, "a");
  add(store, "b");
  EXPECT_TRUE(store.claim("a", "t"));
  EXPECT_FALSE(store.claim("a", "t"));
  EXPECT_FALSE(store.cancel_queued("a", "t"));
  EXPECT_TRUE(store.cancel_queued("b", "t"));
  EXPECT_FALSE(store.claim("b", "t"));
  EXPECT_EQ(store.find("b")->status, kCanceled);
}

TEST_F(JobStoreTest, RecoverRequeuesRunningJobsInSubmissionOrder) {
  {
    JobStore store(db());
    add(store, "a");
    add(store, "b");
    add(store, "c");
    store.claim("b", "t");
    store.finish("c", JobOutcome{kSucceeded, "t", "{}", "{}", std::nullopt, nullptr});
  }
  JobStore after_crash(db());
  EXPECT_EQ(after_crash.recover(), (std::vector<std::string>{"a", "b"}));
  EXPECT_EQ(after_crash.find("b")->status, kQueued);
  EXPECT_FALSE(after_crash.find("b")->started_at);
}

TEST_F(JobStoreTest, FinishStoresTheTraceCompactlyAndRemoveDeletesIt) {
  JobStore store(db());
  add(store, "paper");
  store.claim("paper", "t");
  const Result result = simulate(Scenario{});
  ASSERT_EQ(result.trace.size(), 5001u);
  store.finish("paper", JobOutcome{kSucceeded, "t", "{}", "{}", std::nullopt, &result.trace});

  const auto all = store.trace("paper", {});
  ASSERT_TRUE(all);
  EXPECT_EQ(all->samples, 5001);
  ASSERT_EQ(all->channels.size(), kChannelCount);
  for (std::size_t c = 0; c < kChannelCount; ++c) {
    EXPECT_EQ(all->channels[c].first, kChannelNames[c]);
    EXPECT_TRUE(std::ranges::equal(all->channels[c].second, result.trace.column(c)))
        << kChannelNames[c];  // bit-exact round trip
  }
  const auto some = store.trace("paper", {"tau2", "t"});
  ASSERT_EQ(some->channels.size(), 2u);
  EXPECT_EQ(some->channels[0].first, "tau2");

  // 5001 samples x 17 channels x 8 bytes = 680 kB of data: the file stays under 1 MB.
  Database raw(db());
  raw.exec("PRAGMA wal_checkpoint(TRUNCATE)");
  EXPECT_LT(std::filesystem::file_size(db()), 1'000'000u);

  EXPECT_FALSE(store.remove("missing"));
  EXPECT_TRUE(store.remove("paper"));
  EXPECT_FALSE(store.trace("paper", {}));
  Statement left(raw, "SELECT COUNT(*) FROM trace_channels");
  ASSERT_TRUE(left.step());
  EXPECT_EQ(left.column_int(0), 0);  // ON DELETE CASCADE
}

TEST_F(JobStoreTest, UnfinishedJobsCannotBeRemoved) {
  JobStore store(db());
  add(store, "a");
  EXPECT_FALSE(store.remove("a"));
  store.claim("a", "t");
  EXPECT_FALSE(store.remove("a"));
  EXPECT_TRUE(store.find("a"));
}

TEST_F(JobStoreTest, CountsEveryStatus) {
  JobStore store(db());
  add(store, "a");
  add(store, "b");
  store.claim("b", "t");
  const auto counts = store.count_by_status();
  EXPECT_EQ(counts.size(), 5u);
  EXPECT_EQ(counts.at(kQueued), 1);
  EXPECT_EQ(counts.at(kRunning), 1);
  EXPECT_EQ(counts.at(kSucceeded), 0);
}

}  // namespace
}  // namespace smcsim::server
