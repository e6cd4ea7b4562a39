// What every Store backend promises (store/store.hpp), through open_store() only: run on SQLite
// and, as Pg.StoreContract.*, on PostgreSQL (test_db()). Concurrency here is threads of one
// node; on PostgreSQL each takes its own pooled connection, so the database itself decides.
#include "store/store.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <mutex>
#include <set>
#include <thread>
#include <vector>

#include "smcsim/simulator.hpp"
#include "store/trace_codec.hpp"
#include "temp_dir.hpp"
#include "test_db.hpp"

namespace smcsim::server {
namespace {

class StoreContract : public ::testing::Test {
 protected:
  std::unique_ptr<Store> open(StoreOptions options = {}) {
    return open_store(testing::test_db(dir_.file("store.db")), options);
  }
  static JobRecord add(Store& store, const std::string& id,
                       std::optional<std::string> key = std::nullopt) {
    return store.insert(id, "name-" + id, R"({"spec":")" + id + R"("})", key,
                        "2026-12-16T00:00:00Z");
  }
  // Every block of a stored trace, decoded.
  static Trace read_trace(Store& store, const std::string& id, const Scenario& scenario) {
    const std::optional<TraceInfo> info = store.trace_info(id);
    if (!info) return {};
    std::vector<std::string> blocks;
    for (std::int64_t b = 0; b < info->header.blocks(); ++b) {
      blocks.push_back(store.trace_block(info->job_seq, b).value());
    }
    return decode_trace(info->header, blocks, &scenario);
  }

  testing::TempDir dir_;
};

TEST_F(StoreContract, AnInsertedJobIsFoundQueuedAndItsKeyGivesItBack) {
  const auto store = open();
  const JobRecord a = add(*store, "a", "key-1");
  EXPECT_EQ(a.status, kQueued);
  EXPECT_EQ(a.name, "name-a");
  EXPECT_EQ(a.spec, R"({"spec":"a"})");  // as given, byte for byte
  EXPECT_FALSE(a.started_at);
  const JobRecord again = add(*store, "b", "key-1");
  EXPECT_EQ(again.id, "a");  // the key is taken: nothing inserted
  EXPECT_FALSE(store->find("b"));
  EXPECT_EQ(store->find_by_key("key-1")->id, "a");
  EXPECT_FALSE(store->find_by_key("key-2"));
  EXPECT_FALSE(store->find("missing"));
  EXPECT_TRUE(store->healthy());
}

TEST_F(StoreContract, SixteenThreadsRacingOnOneIdempotencyKeyCreateOneJob) {
  const auto store = open();
  std::vector<std::string> got(16);
  std::vector<std::thread> threads;
  for (std::size_t i = 0; i < got.size(); ++i) {
    threads.emplace_back([&, i] { got[i] = add(*store, "job" + std::to_string(i), "k").id; });
  }
  for (std::thread& t : threads) t.join();
  EXPECT_EQ(std::set<std::string>(got.begin(), got.end()).size(), 1U);
  EXPECT_EQ(store->count_by_status()[kQueued], 1);
}

TEST_F(StoreContract, ListPagesNewestFirstAndFiltersByStatus) {
  const auto store = open();
  for (int i = 0; i < 5; ++i) add(*store, "j" + std::to_string(i));
  ASSERT_TRUE(store->claim("j1", "t"));
  const std::vector<JobRecord> first = store->list(std::nullopt, 2, std::nullopt);
  ASSERT_EQ(first.size(), 2U);
  EXPECT_EQ(first[0].id, "j4");
  EXPECT_EQ(first[1].id, "j3");
  const std::vector<JobRecord> next = store->list(std::nullopt, 10, first[1].seq);
  ASSERT_EQ(next.size(), 3U);
  EXPECT_EQ(next[2].id, "j0");
  const std::vector<JobRecord> running = store->list(std::string(kRunning), 10, std::nullopt);
  ASSERT_EQ(running.size(), 1U);
  EXPECT_EQ(running[0].id, "j1");
  const auto counts = store->count_by_status();
  EXPECT_EQ(counts.at(kQueued), 4);
  EXPECT_EQ(counts.at(kRunning), 1);
  EXPECT_EQ(counts.at(kFailed), 0);
}

TEST_F(StoreContract, AJobIsClaimedByOneOfManyThreadsOrCanceledNeverBoth) {
  const auto store = open();
  add(*store, "a");
  std::atomic<int> claimed{0};
  std::vector<std::thread> threads;
  for (int i = 0; i < 8; ++i) {
    threads.emplace_back([&] { claimed += store->claim("a", "t") ? 1 : 0; });
  }
  for (std::thread& t : threads) t.join();
  EXPECT_EQ(claimed.load(), 1);
  EXPECT_FALSE(store->cancel_queued("a", "t2"));
  add(*store, "b");
  EXPECT_TRUE(store->cancel_queued("b", "t2"));
  EXPECT_FALSE(store->claim("b", "t3"));
  EXPECT_EQ(store->find("b")->status, kCanceled);
  EXPECT_EQ(store->find("b")->finished_at, "t2");
  EXPECT_FALSE(store->remove("a"));  // running: not finished, not removed
}

TEST_F(StoreContract, ReopenedAfterACrashRunningJobsAreQueuedAgainInSubmissionOrder) {
  {
    const auto store = open();
    for (const char* id : {"a", "b", "c"}) add(*store, id);
    ASSERT_TRUE(store->claim("b", "t"));
    store->requeue("a");  // not running: unchanged
  }
  const auto store = open();
  EXPECT_EQ(store->recover(), (std::vector<std::string>{"a", "b", "c"}));
  EXPECT_EQ(store->find("b")->status, kQueued);
  EXPECT_FALSE(store->find("b")->started_at);
}

TEST_F(StoreContract, AFinishedJobKeepsItsTraceBitForBitUntilRemoved) {
  const auto store = open();
  add(*store, "paper");
  ASSERT_TRUE(store->claim("paper", "t"));
  const Scenario scenario;
  const Result result = simulate(scenario);
  const EncodedTrace encoded = encode_trace(result.trace, &scenario);
  store->finish("paper", JobOutcome{kSucceeded, "t2", R"({"m":1})", R"({"b":2})", std::nullopt,
                                    &encoded});
  const JobRecord job = store->find("paper").value();
  EXPECT_EQ(job.status, kSucceeded);
  EXPECT_EQ(job.metrics, R"({"m":1})");
  EXPECT_EQ(job.bounds, R"({"b":2})");
  EXPECT_EQ(job.samples, 5001);
  EXPECT_EQ(job.software, SMCSIM_VERSION);
  const std::optional<TraceInfo> info = store->trace_info("paper");
  ASSERT_TRUE(info);
  EXPECT_TRUE(info->complete);
  EXPECT_FALSE(info->evicted);
  EXPECT_EQ(info->bytes, static_cast<std::int64_t>(encoded.bytes()));
  EXPECT_EQ(info->header.checksum, encoded.header.checksum);
  EXPECT_EQ(store->retained_trace_bytes(), info->bytes);
  EXPECT_TRUE(read_trace(*store, "paper", scenario) == result.trace);  // bit for bit
  EXPECT_FALSE(store->trace_block(info->job_seq, info->header.blocks()));

  EXPECT_TRUE(store->remove("paper"));
  EXPECT_FALSE(store->find("paper"));
  EXPECT_FALSE(store->trace_info("paper"));
  EXPECT_FALSE(store->trace_block(info->job_seq, 0));
  EXPECT_EQ(store->retained_trace_bytes(), 0);
}

TEST_F(StoreContract, RetentionEvictsTheOldestTracesKeepingTheirHeaders) {
  const Scenario scenario;
  const Result result = simulate(scenario);
  const EncodedTrace encoded = encode_trace(result.trace, &scenario);
  const auto b = static_cast<std::int64_t>(encoded.bytes());
  StoreOptions options;
  options.trace_retention_bytes = b * 5 / 2;  // two and a half traces: two are held
  const auto store = open(options);
  for (int i = 0; i < 4; ++i) {
    const std::string id = "j" + std::to_string(i);
    add(*store, id);
    ASSERT_TRUE(store->claim(id, "t"));
    store->finish(id, JobOutcome{kSucceeded, "t", "{}", "{}", std::nullopt, &encoded});
    EXPECT_LE(store->retained_trace_bytes(), b * 5 / 2);
  }
  EXPECT_EQ(store->traces_evicted(), 2);
  for (const char* id : {"j0", "j1"}) {
    const std::optional<TraceInfo> info = store->trace_info(id);
    ASSERT_TRUE(info) << id;
    EXPECT_TRUE(info->evicted) << id;
    EXPECT_EQ(info->header.checksum, encoded.header.checksum) << id;
    EXPECT_FALSE(store->trace_block(info->job_seq, 0)) << id;
  }
  EXPECT_TRUE(read_trace(*store, "j3", scenario) == result.trace);
  EXPECT_EQ(store->evict_traces_over(0), 2);
  EXPECT_EQ(store->retained_trace_bytes(), 0);
}

TEST_F(StoreContract, FourWorkersClaimEveryPointOfASweepExactlyOnceInOrderOfN) {
  const auto store = open();
  SweepRecord sweep;
  sweep.id = "s1";
  sweep.mode = "grid";
  sweep.spec = R"({"mode":"grid"})";
  sweep.total = 200;
  sweep.created_at = "c";
  std::vector<std::string> values;
  for (int i = 0; i < sweep.total; ++i) values.push_back("[" + std::to_string(i) + "]");
  const SweepRecord stored = store->insert_sweep(sweep, values);
  EXPECT_EQ(stored.status, kQueued);
  EXPECT_EQ(store->point_counts("s1").at(kQueued), 200);

  // The first claim marks the sweep running; the runner passes started_at until one succeeds.
  const std::optional<PointRecord> first = store->claim_point("s1", std::string("t0"));
  ASSERT_TRUE(first);
  EXPECT_EQ(first->n, 0);
  EXPECT_EQ(store->find_sweep("s1")->status, kRunning);
  EXPECT_EQ(store->find_sweep("s1")->started_at, "t0");
  store->finish_point("s1", 0, kSucceeded, R"({"n":0})", std::nullopt);

  std::mutex mutex;
  std::vector<std::int64_t> claimed{0};
  std::vector<std::thread> workers;
  // Two workers claim one point at a time, two claim pairs (as the runner does for
  // simulate_pair()) and store both results in one call.
  for (int w = 0; w < 4; ++w) {
    workers.emplace_back([&, pairs = w % 2 == 1] {
      for (;;) {
        const std::vector<PointRecord> got = store->claim_points("s1", std::nullopt, pairs ? 2 : 1);
        if (got.empty()) return;
        EXPECT_LE(got.size(), pairs ? 2U : 1U);
        std::vector<PointResult> results;
        for (const PointRecord& p : got) {
          EXPECT_EQ(p.status, kRunning);
          EXPECT_EQ(p.values, "[" + std::to_string(p.n) + "]");
          results.push_back(
              {p.n, kSucceeded, R"({"n":)" + std::to_string(p.n) + "}", std::nullopt, std::nullopt});
        }
        if (got.size() == 2) {
          EXPECT_LT(got[0].n, got[1].n);  // in order of n
        }
        store->finish_points("s1", results);
        std::lock_guard lock(mutex);
        for (const PointRecord& p : got) claimed.push_back(p.n);
      }
    });
  }
  for (std::thread& t : workers) t.join();
  std::sort(claimed.begin(), claimed.end());
  ASSERT_EQ(claimed.size(), 200U);  // none twice, none left out
  for (std::size_t i = 0; i < claimed.size(); ++i) EXPECT_EQ(claimed[i], std::int64_t(i));
  EXPECT_EQ(store->point_counts("s1").at(kSucceeded), 200);
  EXPECT_EQ(store->point("s1", 137)->metrics, R"({"n":137})");
  EXPECT_FALSE(store->point("s1", 200));
  const std::vector<PointRecord> page = store->points("s1", 10, 5);
  ASSERT_EQ(page.size(), 5U);
  EXPECT_EQ(page.front().n, 10);
  EXPECT_FALSE(store->remove_sweep("s1"));  // still active
  EXPECT_TRUE(store->finish_sweep("s1", kSucceeded, "f", R"({"r":1})", std::nullopt));
  EXPECT_FALSE(store->finish_sweep("s1", kFailed, "f2", std::nullopt, std::nullopt));
  EXPECT_EQ(store->find_sweep("s1")->result, R"({"r":1})");
  EXPECT_TRUE(store->remove_sweep("s1"));
  EXPECT_FALSE(store->find_sweep("s1"));
  EXPECT_TRUE(store->points("s1").empty());
}

TEST_F(StoreContract, AStudyAppendsItsBatchesAndACancelStopsOnlyWhatIsQueued) {
  const auto store = open();
  SweepRecord sweep;
  sweep.id = "study";
  sweep.mode = "optimize";
  sweep.spec = "{}";
  sweep.total = 10;
  sweep.created_at = "c";
  sweep.idempotency_key = "sk";
  store->insert_sweep(sweep, {});
  SweepRecord other = sweep;
  other.id = "other";
  EXPECT_EQ(store->insert_sweep(other, {"[1]"}).id, "study");  // the key is taken
  EXPECT_FALSE(store->find_sweep("other"));
  EXPECT_EQ(store->find_sweep_by_key("sk")->id, "study");

  store->add_running_point("study", 0, R"(["a \"quoted\" \\ value"])", "t0");
  EXPECT_EQ(store->find_sweep("study")->status, kRunning);
  store->add_points("study", 1, {"[1]", "[2]", "[3]"});
  EXPECT_EQ(store->point("study", 0)->values, R"(["a \"quoted\" \\ value"])");
  const std::optional<PointRecord> p1 = store->claim_point("study", std::nullopt);
  ASSERT_TRUE(p1);
  EXPECT_EQ(p1->n, 1);
  store->requeue_point("study", 1);
  EXPECT_EQ(store->point("study", 1)->status, kQueued);
  ASSERT_EQ(store->claim_point("study", std::nullopt)->n, 1);

  // A restart: running points go back to queued, active sweeps are listed oldest first.
  EXPECT_EQ(store->recover_sweeps(), std::vector<std::string>{"study"});
  EXPECT_EQ(store->point_counts("study").at(kQueued), 4);
  ASSERT_EQ(store->claim_point("study", std::nullopt)->n, 0);

  EXPECT_TRUE(store->cancel_sweep("study", "f"));
  EXPECT_FALSE(store->cancel_sweep("study", "f"));
  const auto counts = store->point_counts("study");
  EXPECT_EQ(counts.at(kRunning), 1);  // point 0: its worker is told to stop
  EXPECT_EQ(counts.at(kCanceled), 3);
  EXPECT_FALSE(store->claim_point("study", std::nullopt));
  EXPECT_EQ(store->list_sweeps(10, std::nullopt).size(), 1U);
}

}  // namespace
}  // namespace smcsim::server
