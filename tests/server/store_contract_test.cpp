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
#include "store_claims.hpp"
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
                       std::optional<std::string> key = std::nullopt,
                       std::optional<std::string> shape = std::nullopt) {
    return store
        .insert(id, "name-" + id, R"({"spec":")" + id + R"("})", key, "2026-12-16T00:00:00Z",
                shape, kUnlimitedQueue)
        .value();
  }
  // The insert of a POST under --queue-limit `limit`: nullopt when refused.
  static std::optional<JobRecord> admit(Store& store, const std::string& id, std::int64_t limit,
                                        std::optional<std::string> key = std::nullopt) {
    return store.insert(id, std::nullopt, "{}", key, "2026-12-16T00:00:00Z", std::nullopt, limit);
  }
  // A queued sweep's record as the API would insert it.
  static SweepRecord sweep_record(const std::string& id, const std::string& mode,
                                  std::int64_t total, const std::string& spec = "{}") {
    SweepRecord sweep;
    sweep.id = id;
    sweep.mode = mode;
    sweep.spec = spec;
    sweep.total = total;
    sweep.created_at = "c";
    return sweep;
  }
  // A short lease, so that a claim expires within a test.
  static StoreOptions short_lease() {
    StoreOptions options;
    options.lease = std::chrono::milliseconds(300);
    return options;
  }
  // Polls reap_expired() (with a deadline, never a fixed sleep) until it has taken back
  // `count` claims.
  static void reap_until(Store& store, std::int64_t count) {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
    std::int64_t reaped = 0;
    while (reaped < count && std::chrono::steady_clock::now() < deadline) {
      reaped += store.reap_expired();
      if (reaped < count) std::this_thread::yield();
    }
    ASSERT_EQ(reaped, count) << "the leases did not expire in 20 s";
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

TEST_F(StoreContract, AnInsertIsRefusedOnceTheQueueHoldsItsLimit) {
  const auto store = open();
  for (const char* id : {"a", "b", "c"}) ASSERT_TRUE(admit(*store, id, 3, std::string("k-") + id));
  EXPECT_FALSE(admit(*store, "d", 3));
  EXPECT_FALSE(store->find("d"));
  // A taken key still answers with its job: a client's retry of a POST that was accepted.
  const std::optional<JobRecord> replayed = admit(*store, "e", 3, "k-a");
  ASSERT_TRUE(replayed);
  EXPECT_EQ(replayed->id, "a");
  // Only queued jobs count: a claimed job makes room, a canceled one too.
  ASSERT_EQ(store->claim_jobs("t", 1).size(), 1U);
  EXPECT_TRUE(admit(*store, "f", 3));
  EXPECT_FALSE(admit(*store, "g", 3));
  ASSERT_TRUE(store->cancel_queued("b", "t"));
  EXPECT_TRUE(admit(*store, "h", 3));
  EXPECT_EQ(store->count_queued(), 3);
  // An id inserted already answers its job, full or not: what a retry of an insert whose
  // commit went unheard of finds (PostgreSQL).
  const std::optional<JobRecord> again = admit(*store, "h", 3);
  ASSERT_TRUE(again);
  EXPECT_EQ(again->id, "h");
  EXPECT_EQ(again->status, kQueued);
  EXPECT_EQ(store->count_queued(), 3);
}

TEST_F(StoreContract, ConcurrentInsertsNeverPassTheQueueLimit) {
  // Eight threads, each its own connection on PostgreSQL as a POST on another node would be
  // (the database's lock is what is tested; on SQLite the store's own mutex orders them too).
  // A count read apart from its insert let them pass the limit together: by one job per
  // concurrent POST (42 of 40 with the lock taken out).
  const auto store = open();
  constexpr std::int64_t kLimit = 40;
  std::atomic<int> admitted{0};
  std::vector<std::thread> posters;
  for (int t = 0; t < 8; ++t) {
    posters.emplace_back([&, t] {
      for (int i = 0; i < 25; ++i) {
        if (admit(*store, "job-" + std::to_string(t) + "-" + std::to_string(i), kLimit)) {
          ++admitted;
        }
      }
    });
  }
  for (std::thread& t : posters) t.join();
  EXPECT_EQ(admitted.load(), kLimit);
  EXPECT_EQ(store->count_queued(), kLimit);
}

TEST_F(StoreContract, ListPagesNewestFirstAndFiltersByStatus) {
  const auto store = open();
  for (int i = 0; i < 5; ++i) add(*store, "j" + std::to_string(i));
  testing::claim_next(*store, "j0");
  const std::vector<JobRecord> first = store->list(std::nullopt, 2, std::nullopt);
  ASSERT_EQ(first.size(), 2U);
  EXPECT_EQ(first[0].id, "j4");
  EXPECT_EQ(first[1].id, "j3");
  const std::vector<JobRecord> next = store->list(std::nullopt, 10, first[1].seq);
  ASSERT_EQ(next.size(), 3U);
  EXPECT_EQ(next[2].id, "j0");
  const std::vector<JobRecord> running = store->list(std::string(kRunning), 10, std::nullopt);
  ASSERT_EQ(running.size(), 1U);
  EXPECT_EQ(running[0].id, "j0");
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
    threads.emplace_back([&] {
      for (const JobClaim& c : store->claim_jobs("t", 2)) {
        EXPECT_EQ(c.id, "a");
        EXPECT_EQ(c.attempt, 1);
        ++claimed;
      }
    });
  }
  for (std::thread& t : threads) t.join();
  EXPECT_EQ(claimed.load(), 1);
  EXPECT_EQ(store->find("a")->status, kRunning);
  EXPECT_EQ(store->find("a")->started_at, "t");
  EXPECT_FALSE(store->cancel_queued("a", "t2"));
  add(*store, "b");
  EXPECT_EQ(store->count_queued(), 1);
  EXPECT_TRUE(store->cancel_queued("b", "t2"));
  EXPECT_TRUE(store->claim_jobs("t3", 2).empty());
  EXPECT_EQ(store->count_queued(), 0);
  EXPECT_EQ(store->find("b")->status, kCanceled);
  EXPECT_EQ(store->find("b")->finished_at, "t2");
  EXPECT_FALSE(store->remove("a"));  // running: not finished, not removed
}

TEST_F(StoreContract, TwoJobsAreClaimedTogetherOnlyWhenTheirShapesMatch) {
  const auto store = open();
  add(*store, "a", std::nullopt, "x");
  add(*store, "b", std::nullopt, "x");
  add(*store, "c", std::nullopt, "y");
  add(*store, "d", std::nullopt, "x");
  add(*store, "e");  // no shape: pairs with none
  add(*store, "f");
  const auto ids = [&] {
    std::vector<std::string> out;
    for (const JobClaim& c : store->claim_jobs("t", 2)) out.push_back(c.id);
    return out;
  };
  EXPECT_EQ(ids(), (std::vector<std::string>{"a", "b"}));  // oldest first, in order
  EXPECT_EQ(ids(), (std::vector<std::string>{"c"}));       // d is of another shape
  EXPECT_EQ(ids(), (std::vector<std::string>{"d"}));
  EXPECT_EQ(ids(), (std::vector<std::string>{"e"}));
  EXPECT_EQ(ids(), (std::vector<std::string>{"f"}));
  EXPECT_TRUE(ids().empty());
}

TEST_F(StoreContract, AResultIsStoredOnlyUnderTheCurrentClaim) {
  const auto store = open(short_lease());
  EXPECT_EQ(store->lease(), std::chrono::milliseconds(300));
  add(*store, "a");
  const std::int64_t first = testing::claim_next(*store, "a");
  // The node stalls past its lease: the job goes back to the queue and another claims it.
  reap_until(*store, 1);
  EXPECT_EQ(store->find("a")->status, kQueued);
  const std::int64_t second = testing::claim_next(*store, "a");
  EXPECT_EQ(second, first + 1);
  // The stalled node wakes: its renewal and its result are refused.
  const HeldWork lost = store->renew_leases({{{"a", first}}, {}});
  ASSERT_EQ(lost.jobs.size(), 1U);
  EXPECT_EQ(lost.jobs.front().attempt, first);
  EXPECT_EQ(store->stop_requests({{{"a", first}}, {}}).jobs.size(), 1U);
  EXPECT_FALSE(store->finish("a", JobOutcome{first, kFailed, "late", std::nullopt, std::nullopt,
                                             R"({"late":true})"}));
  EXPECT_EQ(store->find("a")->status, kRunning);
  store->requeue("a", first);  // refused too
  EXPECT_EQ(store->find("a")->status, kRunning);
  // The current claim renews and stores.
  EXPECT_TRUE(store->renew_leases({{{"a", second}}, {}}).empty());
  EXPECT_TRUE(store->stop_requests({{{"a", second}}, {}}).empty());
  EXPECT_TRUE(store->finish("a", JobOutcome{second, kSucceeded, "f", "{}", "{}", std::nullopt}));
  const JobRecord job = store->find("a").value();
  EXPECT_EQ(job.status, kSucceeded);
  EXPECT_EQ(job.finished_at, "f");
  EXPECT_FALSE(job.error);
  EXPECT_FALSE(store->finish("a", JobOutcome{second, kFailed, "again", std::nullopt,
                                             std::nullopt, std::nullopt}));
  EXPECT_EQ(store->find("a")->finished_at, "f");
}

TEST_F(StoreContract, ProgressIsPublishedOnlyUnderTheCurrentClaim) {
  const auto store = open(short_lease());
  add(*store, "a");
  const std::int64_t first = testing::claim_next(*store, "a");
  EXPECT_FALSE(store->find("a")->progress);  // nothing published yet
  store->publish_progress({{{"a", first}, 0.25}});
  // A store that several nodes serve keeps it for the others (PostgreSQL; the cluster test
  // PostgresCluster.AJobRunningOnOneNodeShowsItsProgressOnAnother asserts that); a store one
  // node serves may keep nothing, and must then never answer a value.
  const bool keeps = store->find("a")->progress.has_value();
  if (keeps) {
    EXPECT_EQ(*store->find("a")->progress, 0.25);
  }
  // Its node stalls; the job is claimed again and starts from nothing, and the late node's
  // publication is refused.
  reap_until(*store, 1);
  const std::int64_t second = testing::claim_next(*store, "a");
  EXPECT_FALSE(store->find("a")->progress);
  store->publish_progress({{{"a", first}, 0.75}});
  EXPECT_FALSE(store->find("a")->progress);
  store->publish_progress({{{"a", second}, 0.125}, {{"gone", 1}, 0.5}});
  if (keeps) {
    EXPECT_EQ(store->find("a")->progress, 0.125);
  }
  EXPECT_FALSE(store->find("gone"));
}

TEST_F(StoreContract, ACancelAskedOfARunningJobReachesItsHolder) {
  const auto store = open();
  add(*store, "a");
  EXPECT_FALSE(store->request_cancel("a"));  // queued: cancel_queued's case
  const std::int64_t attempt = testing::claim_next(*store, "a");
  const HeldWork held{{{"a", attempt}}, {}};
  EXPECT_TRUE(store->stop_requests(held).empty());
  EXPECT_TRUE(store->request_cancel("a"));
  ASSERT_EQ(store->stop_requests(held).jobs.size(), 1U);
  // Its holder stores it canceled, under its claim.
  EXPECT_TRUE(store->finish("a", JobOutcome{attempt, kCanceled, "f", std::nullopt,
                                            std::nullopt, std::nullopt}));
  EXPECT_EQ(store->find("a")->status, kCanceled);
  EXPECT_FALSE(store->request_cancel("a"));
}

TEST_F(StoreContract, ReopenedAfterACrashExpiredClaimsAreQueuedAgainInSubmissionOrder) {
  std::int64_t first = 0;
  {
    const auto store = open(short_lease());
    for (const char* id : {"a", "b", "c"}) add(*store, id);
    first = testing::claim_next(*store, "a");
    store->requeue("b", 1);  // not running: unchanged
  }
  const auto store = open(short_lease());
  // The claim's lease runs out (at once on SQLite, whose file one process owns).
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  std::int64_t recovered = 0;
  while (recovered == 0 && std::chrono::steady_clock::now() < deadline) {
    recovered = store->recover();
  }
  EXPECT_EQ(recovered, 1);
  EXPECT_EQ(store->find("a")->status, kQueued);
  EXPECT_FALSE(store->find("a")->started_at);
  EXPECT_EQ(store->count_queued(), 3);
  EXPECT_EQ(testing::claim_next(*store, "a"), first + 1);
  testing::claim_next(*store, "b");
  testing::claim_next(*store, "c");
}

TEST_F(StoreContract, AFinishedJobKeepsItsTraceBitForBitUntilRemoved) {
  const auto store = open();
  add(*store, "paper");
  const std::int64_t attempt = testing::claim_next(*store, "paper");
  const Scenario scenario;
  const Result result = simulate(scenario);
  const EncodedTrace encoded = encode_trace(result.trace, &scenario);
  ASSERT_TRUE(store->finish("paper", JobOutcome{attempt, kSucceeded, "t2", R"({"m":1})",
                                                R"({"b":2})", std::nullopt, &encoded}));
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
    const std::int64_t attempt = testing::claim_next(*store, id);
    ASSERT_TRUE(
        store->finish(id, JobOutcome{attempt, kSucceeded, "t", "{}", "{}", std::nullopt, &encoded}));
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
  const SweepRecord sweep = sweep_record("s1", "grid", 200, R"({"mode":"grid"})");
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
  EXPECT_EQ(first->attempt, 1);
  EXPECT_TRUE(store->finish_point("s1", 0, first->attempt, kSucceeded, R"({"n":0})", std::nullopt));

  std::mutex mutex;
  std::vector<std::int64_t> claimed{0};
  std::vector<std::thread> workers;
  // Two workers claim one point at a time, two claim pairs (as the runner does for
  // simulate_pair()) and store both results in one call. Two of them (one of each) take
  // their next points with their results (finish_and_claim_points(), as a runner does when
  // nothing else waits for it).
  for (int w = 0; w < 4; ++w) {
    workers.emplace_back([&, pairs = w % 2 == 1, together = w >= 2] {
      std::vector<PointRecord> got;
      for (;;) {
        if (got.empty()) got = store->claim_points("s1", std::nullopt, pairs ? 2 : 1);
        if (got.empty()) return;
        EXPECT_LE(got.size(), pairs ? 2U : 1U);
        std::vector<PointResult> results;
        for (const PointRecord& p : got) {
          EXPECT_EQ(p.status, kRunning);
          EXPECT_EQ(p.values, "[" + std::to_string(p.n) + "]");
          EXPECT_EQ(p.attempt, 1);
          results.push_back({p.n, p.attempt, kSucceeded, R"({"n":)" + std::to_string(p.n) + "}",
                             std::nullopt, std::nullopt});
        }
        if (got.size() == 2) {
          EXPECT_LT(got[0].n, got[1].n);  // in order of n
        }
        {
          std::lock_guard lock(mutex);
          for (const PointRecord& p : got) claimed.push_back(p.n);
        }
        if (together) {
          Store::FinishedAndClaimed done =
              store->finish_and_claim_points("s1", results, pairs ? 2 : 1);
          EXPECT_EQ(done.stored, results.size());
          got = std::move(done.claimed);
        } else {
          EXPECT_EQ(store->finish_points("s1", results), results.size());
          got.clear();
        }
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
  EXPECT_EQ(store->active_sweeps(), std::vector<std::string>{"s1"});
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
  SweepRecord sweep = sweep_record("study", "optimize", 10);
  sweep.idempotency_key = "sk";
  store->insert_sweep(sweep, {});
  SweepRecord other = sweep;
  other.id = "other";
  EXPECT_EQ(store->insert_sweep(other, {"[1]"}).id, "study");  // the key is taken
  EXPECT_FALSE(store->find_sweep("other"));
  EXPECT_EQ(store->find_sweep_by_key("sk")->id, "study");

  // The planner sees the stored points and appends after them.
  const auto plan = [&](std::vector<std::string> values) {
    return store->plan_points("study", 1, [&](const std::vector<PointRecord>& stored) {
      // From point 1 on.
      const std::size_t all = store->points("study").size();
      EXPECT_EQ(stored.size(), all > 0 ? all - 1 : 0);
      if (!stored.empty()) {
        EXPECT_EQ(stored.front().n, 1);
      }
      return values;
    });
  };
  EXPECT_EQ(plan({R"(["a \"quoted\" \\ value"])"}), 1);
  EXPECT_EQ(plan({}), 0);
  EXPECT_EQ(plan({"[1]", "[2]", "[3]"}), 3);
  EXPECT_EQ(store->point("study", 0)->values, R"(["a \"quoted\" \\ value"])");
  EXPECT_EQ(store->point("study", 3)->values, "[3]");
  EXPECT_EQ(store->point_counts("study").at(kQueued), 4);
  // A restart with nothing running: the active sweeps, oldest first.
  EXPECT_EQ(store->recover_sweeps(), std::vector<std::string>{"study"});
  const std::optional<PointRecord> p0 = store->claim_point("study", std::string("t0"));
  ASSERT_TRUE(p0);
  EXPECT_EQ(p0->n, 0);
  EXPECT_EQ(store->find_sweep("study")->status, kRunning);
  const std::optional<PointRecord> p1 = store->claim_point("study", std::nullopt);
  ASSERT_TRUE(p1);
  EXPECT_EQ(p1->n, 1);
  store->requeue_point("study", 1, p1->attempt + 1);  // not its claim: refused
  EXPECT_EQ(store->point("study", 1)->status, kRunning);
  store->requeue_point("study", 1, p1->attempt);
  EXPECT_EQ(store->point("study", 1)->status, kQueued);
  const std::optional<PointRecord> again = store->claim_point("study", std::nullopt);
  ASSERT_TRUE(again);
  EXPECT_EQ(again->n, 1);
  EXPECT_EQ(again->attempt, p1->attempt + 1);
  // A late result of the first claim is refused; the current one is stored.
  EXPECT_FALSE(store->finish_point("study", 1, p1->attempt, kSucceeded, "{}", std::nullopt));
  EXPECT_EQ(store->point("study", 1)->status, kRunning);

  EXPECT_TRUE(store->cancel_sweep("study", "f"));
  EXPECT_FALSE(store->cancel_sweep("study", "f"));
  const auto counts = store->point_counts("study");
  EXPECT_EQ(counts.at(kRunning), 2);  // points 0 and 1: their workers are told to stop
  EXPECT_EQ(counts.at(kCanceled), 2);
  EXPECT_EQ(store->stop_requests({{}, {{"study", 0, p0->attempt}}}).points.size(), 1U);
  EXPECT_EQ(store->plan_points("study", 0, [](const std::vector<PointRecord>&) {
    return std::vector<std::string>{"[9]"};
  }), 0);  // no longer active
  EXPECT_TRUE(store->active_sweeps().empty());
  EXPECT_FALSE(store->claim_point("study", std::nullopt));
  EXPECT_EQ(store->list_sweeps(10, std::nullopt).size(), 1U);
}

TEST_F(StoreContract, AnExpiredPointIsClaimedAgainAndOnlyItsNewClaimStores) {
  const auto store = open(short_lease());
  const SweepRecord sweep = sweep_record("g", "grid", 2);
  store->insert_sweep(sweep, {"[0]", "[1]"});
  const std::vector<PointRecord> first = store->claim_points("g", std::string("t"), 2);
  ASSERT_EQ(first.size(), 2U);
  // Point 1's holder renews; point 0's stalls.
  reap_until(*store, 2);
  const std::vector<PointRecord> second = store->claim_points("g", std::nullopt, 2);
  ASSERT_EQ(second.size(), 2U);
  EXPECT_EQ(second[0].attempt, first[0].attempt + 1);
  const HeldWork lost = store->renew_leases({{}, {{"g", 0, first[0].attempt}}});
  EXPECT_EQ(lost.points.size(), 1U);
  std::vector<PointResult> late;
  for (const PointRecord& p : first) late.push_back({p.n, p.attempt, kFailed, {}, "late", {}});
  EXPECT_EQ(store->finish_points("g", late), 0U);
  std::vector<PointResult> current;
  for (const PointRecord& p : second) current.push_back({p.n, p.attempt, kSucceeded, "{}", {}, {}});
  EXPECT_EQ(store->finish_points("g", current), 2U);
  EXPECT_EQ(store->point_counts("g").at(kSucceeded), 2);
  EXPECT_FALSE(store->point("g", 0)->error);
}

TEST_F(StoreContract, ResultsStoredWithTheNextClaimAreFencedAndStopAtTheSweepsEnd) {
  const auto store = open();
  store->insert_sweep(sweep_record("g", "grid", 6), {"[0]", "[1]", "[2]", "[3]", "[4]", "[5]"});
  const std::vector<PointRecord> first = store->claim_points("g", std::string("t"), 2);
  ASSERT_EQ(first.size(), 2U);
  std::vector<PointResult> results;
  for (const PointRecord& p : first) results.push_back({p.n, p.attempt, kSucceeded, "{}", {}, {}});
  Store::FinishedAndClaimed done = store->finish_and_claim_points("g", results, 2);
  EXPECT_EQ(done.stored, 2U);
  ASSERT_EQ(done.claimed.size(), 2U);
  EXPECT_EQ(done.claimed[0].n, 2);
  EXPECT_EQ(done.claimed[1].n, 3);
  EXPECT_EQ(done.claimed[0].status, kRunning);
  EXPECT_EQ(done.claimed[0].attempt, 1);
  auto counts = store->point_counts("g");
  EXPECT_EQ(counts.at(kSucceeded), 2);
  EXPECT_EQ(counts.at(kRunning), 2);
  EXPECT_EQ(counts.at(kQueued), 2);
  // Results under a claim that is not current are refused; the claim beside them still holds.
  std::vector<PointResult> stale;
  for (const PointRecord& p : done.claimed) stale.push_back({p.n, p.attempt + 5, kFailed, {}, "x", {}});
  const Store::FinishedAndClaimed refused = store->finish_and_claim_points("g", stale, 1);
  EXPECT_EQ(refused.stored, 0U);
  ASSERT_EQ(refused.claimed.size(), 1U);
  EXPECT_EQ(refused.claimed[0].n, 4);
  // Canceled: the running points' results are still stored, and nothing more is claimed.
  EXPECT_TRUE(store->cancel_sweep("g", "f"));
  std::vector<PointResult> last;
  for (const PointRecord& p : done.claimed) last.push_back({p.n, p.attempt, kSucceeded, "{}", {}, {}});
  const Store::FinishedAndClaimed after = store->finish_and_claim_points("g", last, 2);
  EXPECT_EQ(after.stored, 2U);
  EXPECT_TRUE(after.claimed.empty());
  counts = store->point_counts("g");
  EXPECT_EQ(counts.at(kSucceeded), 4);
  EXPECT_EQ(counts.at(kCanceled), 1);  // point 5, queued when the sweep was canceled
}

TEST_F(StoreContract, OnePlannerAtATimeAppendsToASweep) {
  const auto store = open();
  const SweepRecord sweep = sweep_record("s", "optimize", 40);
  store->insert_sweep(sweep, {});
  // Four planners race (as the nodes of a cluster do): each appends one point after those
  // it sees, so two inside at once would append at the same n.
  std::atomic<int> inside{0};
  std::atomic<int> most{0};
  std::vector<std::thread> planners;
  for (int t = 0; t < 4; ++t) {
    planners.emplace_back([&] {
      for (int i = 0; i < 10; ++i) {
        store->plan_points("s", 0, [&](const std::vector<PointRecord>& stored) {
          const int now = ++inside;
          most = std::max(most.load(), now);
          std::vector<std::string> values{"[" + std::to_string(stored.size()) + "]"};
          --inside;
          return values;
        });
      }
    });
  }
  for (std::thread& t : planners) t.join();
  EXPECT_EQ(most.load(), 1);
  const std::vector<PointRecord> points = store->points("s");
  ASSERT_EQ(points.size(), 40U);
  for (std::size_t n = 0; n < points.size(); ++n) {
    EXPECT_EQ(points[n].values, "[" + std::to_string(n) + "]");
  }
}

}  // namespace
}  // namespace smcsim::server
