#include "store/sqlite_store.hpp"

#include <gtest/gtest.h>

#include "build_info.hpp"
#include "store_claims.hpp"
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

  static JobRecord add(SqliteStore& store, const std::string& id,
                       std::optional<std::string> key = std::nullopt) {
    return store
        .insert(id, "name-" + id, "{\"spec\":\"" + id + "\"}", key, "2026-12-13T00:00:00Z",
                std::nullopt, kUnlimitedQueue)
        .value();
  }

  testing::TempDir dir_;
};

TEST_F(JobStoreTest, MigratesToTheCurrentSchemaVersionOnce) {
  { SqliteStore store(db()); }
  SqliteStore reopened(db());  // a second open must not re-run the migration
  Database raw(db());
  Statement v(raw, "PRAGMA user_version");
  ASSERT_TRUE(v.step());
  EXPECT_EQ(v.column_int(0), SqliteStore::kSchemaVersion);
}

TEST_F(JobStoreTest, MetricsOfSchema4KeepTheirFirstEntryTimeAsFirstReachTime) {
  // Until schema 4, reaching_time was the first time ||s|| got within the threshold: kept
  // under its new name, and no reaching_time (when the run settled is not in the metrics).
  // Schema 4 as this store's tables less the column schema 5 adds.
  {
    SqliteStore store(db());
    add(store, "old");
    add(store, "never");
    add(store, "new");
  }
  {
    Database raw(db());
    raw.exec(
        R"sql(UPDATE jobs SET metrics = '{"rms_ee_error":1,"reaching_time":0.25}' WHERE id = 'old';
UPDATE jobs SET metrics = '{"rms_ee_error":2,"reaching_time":null}' WHERE id = 'never';
UPDATE jobs SET metrics = '{"first_reach_time":0,"reaching_time":null}' WHERE id = 'new';
INSERT INTO sweeps (id, mode, status, spec, total, created_at)
  VALUES ('sw', 'grid', 'succeeded', '{}', 1, 'c');
INSERT INTO sweep_points (sweep_seq, n, vals, status, metrics)
  VALUES ((SELECT seq FROM sweeps WHERE id = 'sw'), 0, '[1]', 'succeeded', '{"reaching_time":0.5}');
ALTER TABLE jobs DROP COLUMN software_commit;
ALTER TABLE jobs DROP COLUMN shape;
ALTER TABLE jobs DROP COLUMN attempt;
ALTER TABLE jobs DROP COLUMN lease_until;
ALTER TABLE jobs DROP COLUMN cancel_requested;
ALTER TABLE sweep_points DROP COLUMN attempt;
ALTER TABLE sweep_points DROP COLUMN lease_until;
PRAGMA user_version = 4;)sql");
  }
  SqliteStore store(db());
  EXPECT_EQ(store.find("old")->metrics, R"({"rms_ee_error":1,"first_reach_time":0.25})");
  EXPECT_EQ(store.find("never")->metrics, R"({"rms_ee_error":2,"first_reach_time":null})");
  EXPECT_EQ(store.find("new")->metrics, R"({"first_reach_time":0,"reaching_time":null})");
  EXPECT_EQ(store.points("sw").at(0).metrics, R"({"first_reach_time":0.5})");
  EXPECT_FALSE(store.find("old")->software_commit);  // unknown: not recorded then
}

TEST_F(JobStoreTest, RefusesADatabaseFromANewerVersion) {
  { SqliteStore store(db()); }
  {
    Database raw(db());
    raw.exec("PRAGMA user_version = 99");
  }
  EXPECT_THROW(SqliteStore{db()}, StoreError);
}

TEST_F(JobStoreTest, InsertThenFindGivesTheQueuedJob) {
  SqliteStore store(db());
  const JobRecord r = add(store, "a");
  EXPECT_EQ(r.status, kQueued);
  const auto found = store.find("a");
  ASSERT_TRUE(found);
  EXPECT_EQ(found->name, "name-a");
  EXPECT_EQ(found->spec, "{\"spec\":\"a\"}");
  EXPECT_FALSE(store.find("missing"));
}

TEST_F(JobStoreTest, AnIdempotencyKeyReturnsTheJobThatHoldsIt) {
  SqliteStore store(db());
  add(store, "first", "key-1");
  const JobRecord again = add(store, "second", "key-1");
  EXPECT_EQ(again.id, "first");
  EXPECT_FALSE(store.find("second"));
  EXPECT_EQ(store.find_by_key("key-1")->id, "first");
}

TEST_F(JobStoreTest, ListPagesNewestFirstAndFiltersByStatus) {
  SqliteStore store(db());
  for (int i = 0; i < 7; ++i) add(store, "j" + std::to_string(i));
  testing::claim_next(store, "j0");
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
  EXPECT_EQ(running[0].id, "j0");
}

TEST_F(JobStoreTest, AJobIsClaimedOrCanceledNeverBoth) {
  SqliteStore store(db());
  add(store, "a");
  add(store, "b");
  EXPECT_EQ(testing::claim_next(store, "a"), 1);
  EXPECT_FALSE(store.cancel_queued("a", "t"));
  EXPECT_TRUE(store.cancel_queued("b", "t"));
  EXPECT_TRUE(store.claim_jobs("t", 2).empty());
  EXPECT_EQ(store.find("b")->status, kCanceled);
}

TEST_F(JobStoreTest, RecoverRequeuesEveryRunningJobWhateverItsLease) {
  {
    SqliteStore store(db());
    add(store, "a");
    add(store, "b");
    add(store, "c");
    testing::claim_next(store, "a");
    const std::int64_t b = testing::claim_next(store, "b");
    ASSERT_TRUE(store.finish("b", JobOutcome{b, kSucceeded, "t", "{}", "{}", std::nullopt, nullptr}));
  }
  // One process owns the file: a's lease (10 s) need not run out.
  SqliteStore after_crash(db());
  EXPECT_EQ(after_crash.recover(), 1);
  EXPECT_EQ(after_crash.find("a")->status, kQueued);
  EXPECT_FALSE(after_crash.find("a")->started_at);
  EXPECT_EQ(testing::claim_next(after_crash, "a"), 2);
  testing::claim_next(after_crash, "c");
}

// Reads every block of a stored trace and decodes it.
Trace read_trace(SqliteStore& store, const std::string& id, const Scenario* scenario) {
  const std::optional<TraceInfo> info = store.trace_info(id);
  if (!info) return {};
  std::vector<std::string> blocks;
  for (std::int64_t b = 0; b < info->header.blocks(); ++b) {
    blocks.push_back(store.trace_block(info->job_seq, b).value());
  }
  return decode_trace(info->header, blocks, scenario);
}

TEST_F(JobStoreTest, FinishStoresTheTraceCompactlyAndRemoveDeletesIt) {
  SqliteStore store(db());
  add(store, "paper");
  const std::int64_t attempt = testing::claim_next(store, "paper");
  const Scenario scenario;
  const Result result = simulate(scenario);
  ASSERT_EQ(result.trace.size(), 5001u);
  const EncodedTrace encoded = encode_trace(result.trace, &scenario);
  ASSERT_TRUE(store.finish("paper",
                           JobOutcome{attempt, kSucceeded, "t", "{}", "{}", std::nullopt, &encoded}));

  const std::optional<TraceInfo> info = store.trace_info("paper");
  ASSERT_TRUE(info);
  EXPECT_EQ(info->header.samples, 5001);
  EXPECT_TRUE(info->complete);
  EXPECT_EQ(info->bytes, static_cast<std::int64_t>(encoded.bytes()));
  EXPECT_EQ(store.find("paper")->samples, 5001);
  EXPECT_EQ(store.find("paper")->software, SMCSIM_VERSION);
  EXPECT_EQ(store.find("paper")->software_commit, std::string(software_commit()));
  EXPECT_TRUE(read_trace(store, "paper", &scenario) == result.trace);  // bit for bit

  // 680 kB of samples, under 100 kB stored: the file stays under 200 kB (pages, schema).
  Database raw(db());
  raw.exec("PRAGMA wal_checkpoint(TRUNCATE)");
  EXPECT_LT(std::filesystem::file_size(db()), 200'000u);

  EXPECT_FALSE(store.remove("missing"));
  EXPECT_TRUE(store.remove("paper"));
  EXPECT_FALSE(store.trace_info("paper"));
  EXPECT_FALSE(store.trace_block(info->job_seq, 0));
  Statement left(raw, "SELECT (SELECT COUNT(*) FROM traces) + (SELECT COUNT(*) FROM trace_blocks)");
  ASSERT_TRUE(left.step());
  EXPECT_EQ(left.column_int(0), 0);  // ON DELETE CASCADE
}

TEST_F(JobStoreTest, AnIncompleteTraceIsMarked) {
  SqliteStore store(db());
  add(store, "stopped");
  const std::int64_t attempt = testing::claim_next(store, "stopped");
  Scenario s;
  const Result result = simulate(s, [](double done) { return done < 0.3; });
  ASSERT_EQ(result.outcome, Outcome::kCanceled);
  const EncodedTrace encoded = encode_trace(result.trace, &s);
  JobOutcome outcome{attempt, kCanceled, "t", std::nullopt, std::nullopt, std::nullopt, &encoded};
  outcome.trace_complete = false;
  ASSERT_TRUE(store.finish("stopped", outcome));
  EXPECT_FALSE(store.trace_info("stopped")->complete);
  EXPECT_TRUE(read_trace(store, "stopped", &s) == result.trace);
}

// Schema 3 as that release created it: the tables a trace and its job touch, and user_version.
constexpr const char* kSchema3 = R"sql(
CREATE TABLE jobs (
  seq INTEGER PRIMARY KEY AUTOINCREMENT, id TEXT NOT NULL UNIQUE, name TEXT,
  status TEXT NOT NULL CHECK (status IN ('queued', 'running', 'succeeded', 'failed', 'canceled')),
  spec TEXT NOT NULL, idempotency_key TEXT UNIQUE, created_at TEXT NOT NULL, started_at TEXT,
  finished_at TEXT, metrics TEXT, bounds TEXT, error TEXT, samples INTEGER NOT NULL DEFAULT 0);
CREATE INDEX jobs_by_status ON jobs (status, seq);
CREATE TABLE trace_channels (
  job_seq INTEGER NOT NULL REFERENCES jobs (seq) ON DELETE CASCADE, channel TEXT NOT NULL,
  data BLOB NOT NULL, PRIMARY KEY (job_seq, channel));
CREATE TABLE sweeps (
  seq INTEGER PRIMARY KEY AUTOINCREMENT, id TEXT NOT NULL UNIQUE, name TEXT,
  mode TEXT NOT NULL CHECK (mode IN ('grid', 'random', 'search', 'optimize')),
  status TEXT NOT NULL CHECK (status IN ('queued', 'running', 'succeeded', 'failed', 'canceled')),
  spec TEXT NOT NULL, idempotency_key TEXT UNIQUE, total INTEGER NOT NULL,
  created_at TEXT NOT NULL, started_at TEXT, finished_at TEXT, result TEXT, error TEXT);
CREATE INDEX sweeps_by_status ON sweeps (status, seq);
CREATE TABLE sweep_points (
  sweep_seq INTEGER NOT NULL REFERENCES sweeps (seq) ON DELETE CASCADE, n INTEGER NOT NULL,
  vals TEXT NOT NULL,
  status TEXT NOT NULL CHECK (status IN ('queued', 'running', 'succeeded', 'failed', 'canceled')),
  metrics TEXT, error TEXT, samples TEXT, PRIMARY KEY (sweep_seq, n)) WITHOUT ROWID;
CREATE INDEX sweep_points_by_status ON sweep_points (sweep_seq, status, n);
PRAGMA user_version = 3;
)sql";

TEST_F(JobStoreTest, ADatabaseOfSchema3UpgradesInPlaceAndKeepsEveryTraceBitForBit) {
  Scenario line;
  line.trajectory = Line{};
  line.controller = SuperTwisting{};
  const std::vector<Trace> traces = {simulate(Scenario{}).trace, simulate(line).trace};
  {
    Database old(db());
    old.exec(kSchema3);
    for (std::size_t j = 0; j < traces.size(); ++j) {
      const std::string id = "old" + std::to_string(j);
      Statement job(old,
                    "INSERT INTO jobs (id, status, spec, created_at, finished_at, metrics, samples) "
                    "VALUES (?, 'succeeded', '{}', 'c', 'f', '{\"rms_ee_error\":1}', ?)");
      job.bind(1, id).bind(2, static_cast<std::int64_t>(traces[j].size()));
      job.step();
      Statement put(old,
                    "INSERT INTO trace_channels (job_seq, channel, data) "
                    "VALUES ((SELECT seq FROM jobs WHERE id = ?), ?, ?)");
      for (std::size_t c = 0; c < kIdealChannelCount; ++c) {
        put.reset();
        put.bind(1, id).bind(2, kChannelNames[c]);
        put.bind_blob(3, traces[j].column(c).data(), traces[j].size() * sizeof(double));
        put.step();
      }
    }
    old.exec("INSERT INTO jobs (id, status, spec, created_at) VALUES ('waiting', 'queued', '{}', 'c')");
    old.exec("INSERT INTO sweeps (id, mode, status, spec, total, created_at) "
             "VALUES ('sw', 'grid', 'succeeded', '{}', 1, 'c')");
  }
  SqliteStore store(db());
  for (std::size_t j = 0; j < traces.size(); ++j) {
    const std::string id = "old" + std::to_string(j);
    const std::optional<JobRecord> job = store.find(id);
    ASSERT_TRUE(job);
    EXPECT_EQ(job->metrics, "{\"rms_ee_error\":1}");
    EXPECT_FALSE(job->software);  // unknown: simulated before the column existed
    EXPECT_FALSE(job->software_commit);
    const std::optional<TraceInfo> info = store.trace_info(id);
    ASSERT_TRUE(info);
    EXPECT_FALSE(info->header.replayed);  // self-contained: the migration reads no spec
    EXPECT_TRUE(read_trace(store, id, nullptr) == traces[j]);
  }
  EXPECT_EQ(store.recover(), 0);
  EXPECT_EQ(store.find("waiting")->status, kQueued);
  EXPECT_EQ(store.count_queued(), 1);
  EXPECT_TRUE(store.find_sweep("sw"));
  Database raw(db());
  Statement gone(raw, "SELECT COUNT(*) FROM sqlite_schema WHERE name = 'trace_channels'");
  ASSERT_TRUE(gone.step());
  EXPECT_EQ(gone.column_int(0), 0);
}

// The running total against the table it sums.
std::int64_t summed_trace_bytes(const std::string& path) {
  Database raw(path);
  Statement sum(raw, "SELECT COALESCE(SUM(bytes), 0) FROM traces WHERE evicted = 0");
  sum.step();
  return sum.column_int(0);
}

std::int64_t blocks_of(const std::string& path, std::int64_t job_seq) {
  Database raw(path);
  Statement count(raw, "SELECT COUNT(*) FROM trace_blocks WHERE job_seq = ?");
  count.bind(1, job_seq);
  count.step();
  return count.column_int(0);
}

// Inserts, claims and finishes job `id` with `trace`.
void finish_with(SqliteStore& store, const std::string& id, const EncodedTrace& trace) {
  store.insert(id, std::nullopt, "{}", std::nullopt, "c", std::nullopt,
                 kUnlimitedQueue);
  const std::int64_t attempt = testing::claim_next(store, id);
  ASSERT_TRUE(store.finish(id, JobOutcome{attempt, kSucceeded, "t", "{}", "{}", std::nullopt, &trace}));
}

TEST_F(JobStoreTest, RetentionEvictsTheOldestTracesKeepingTheirHeadersAndARunningTotal) {
  const Scenario scenario;
  const Result result = simulate(scenario);
  const EncodedTrace encoded = encode_trace(result.trace, &scenario);
  const auto b = static_cast<std::int64_t>(encoded.bytes());
  // Room for two and a half paper traces: two are held after each finish.
  SqliteStore store(db(), 0, b * 5 / 2);
  EXPECT_EQ(store.trace_retention(), b * 5 / 2);
  // j1 is inserted before j0 but finishes after it: eviction goes by seq, not finish order.
  store.insert("j1", std::nullopt, "{}", std::nullopt, "c", std::nullopt,
                 kUnlimitedQueue);
  const std::int64_t j1 = testing::claim_next(store, "j1");
  for (int i : {0, 2, 3, 4, 5}) {
    finish_with(store, "j" + std::to_string(i), encoded);
    if (i == 0) {
      ASSERT_TRUE(
          store.finish("j1", JobOutcome{j1, kSucceeded, "t", "{}", "{}", std::nullopt, &encoded}));
    }
    EXPECT_LE(store.retained_trace_bytes(), b * 5 / 2);
    EXPECT_EQ(store.retained_trace_bytes(), summed_trace_bytes(db()));
  }
  EXPECT_EQ(store.retained_trace_bytes(), 2 * b);
  EXPECT_EQ(store.traces_evicted(), 4);
  for (const char* id : {"j1", "j0", "j2", "j3"}) {
    const std::optional<TraceInfo> info = store.trace_info(id);
    ASSERT_TRUE(info) << id;  // the header stays
    EXPECT_TRUE(info->evicted) << id;
    EXPECT_EQ(info->header.checksum, encoded.header.checksum) << id;
    EXPECT_EQ(info->header.samples, 5001) << id;
    EXPECT_EQ(info->bytes, b) << id;
    EXPECT_FALSE(store.trace_block(info->job_seq, 0)) << id;
    EXPECT_EQ(blocks_of(db(), info->job_seq), 0) << id;
    // The job itself is untouched: spec, metrics, samples.
    EXPECT_EQ(store.find(id)->metrics, "{}");
    EXPECT_EQ(store.find(id)->samples, 5001);
  }
  for (const char* id : {"j4", "j5"}) {
    EXPECT_FALSE(store.trace_info(id)->evicted) << id;
    EXPECT_TRUE(read_trace(store, id, &scenario) == result.trace) << id;
  }
  // Deleting a held job gives its bytes back; deleting an evicted one changes nothing.
  EXPECT_TRUE(store.remove("j0"));
  EXPECT_EQ(store.retained_trace_bytes(), 2 * b);
  EXPECT_TRUE(store.remove("j4"));
  EXPECT_EQ(store.retained_trace_bytes(), b);
  EXPECT_EQ(store.retained_trace_bytes(), summed_trace_bytes(db()));
  // Explicitly: nothing is evicted under the cap, everything over zero.
  EXPECT_EQ(store.evict_traces_over(b), 0);
  EXPECT_EQ(store.evict_traces_over(0), 1);
  EXPECT_EQ(store.retained_trace_bytes(), 0);
  EXPECT_TRUE(store.trace_info("j5")->evicted);
}

TEST_F(JobStoreTest, TheRunningTotalIsSummedAtOpenAndALowerRetentionEvictsThere) {
  const Scenario scenario;
  const EncodedTrace encoded = encode_trace(simulate(scenario).trace, &scenario);
  const auto b = static_cast<std::int64_t>(encoded.bytes());
  {
    SqliteStore store(db());  // retention off: every trace kept
    for (int i = 0; i < 4; ++i) finish_with(store, "k" + std::to_string(i), encoded);
    EXPECT_EQ(store.retained_trace_bytes(), 4 * b);
    EXPECT_EQ(store.evict_traces_over(3 * b), 1);  // callable without a retention too
  }
  {
    SqliteStore reopened(db());
    EXPECT_EQ(reopened.retained_trace_bytes(), 3 * b);
    EXPECT_FALSE(reopened.trace_retention());
  }
  SqliteStore capped(db(), 0, b + b / 2);
  EXPECT_EQ(capped.retained_trace_bytes(), b);
  EXPECT_EQ(capped.traces_evicted(), 2);
  EXPECT_TRUE(capped.trace_info("k2")->evicted);
  EXPECT_FALSE(capped.trace_info("k3")->evicted);
}

TEST_F(JobStoreTest, AFullDatabaseEvictsTheOldestTracesAndRetriesOnceWithARetention) {
  const Scenario scenario;
  const Result result = simulate(scenario);
  const EncodedTrace encoded = encode_trace(result.trace, &scenario);
  constexpr std::uint64_t kCap = 1u << 20;  // --max-db-mb 1: about ten paper traces
  // Without a retention the database fills and a write fails with full().
  int fitted = 0;
  {
    SqliteStore store(dir_.file("plain.db"), kCap);
    for (; fitted < 100; ++fitted) {
      try {
        finish_with(store, "p" + std::to_string(fitted), encoded);
      } catch (const StoreError& e) {
        EXPECT_TRUE(e.full()) << e.what();
        break;
      }
    }
    ASSERT_LT(fitted, 100) << "100 paper traces fitted into 1 MiB";
    ASSERT_GE(fitted, 3);
  }
  // With a retention far above the cap, only the full database evicts: three times as many
  // jobs all store, the oldest traces make room, the newest reads back bit for bit.
  SqliteStore store(db(), kCap, std::int64_t{1} << 30);
  for (int i = 0; i < 3 * fitted; ++i) {
    ASSERT_NO_THROW(finish_with(store, "r" + std::to_string(i), encoded)) << i;
    EXPECT_EQ(store.find("r" + std::to_string(i))->status, kSucceeded);
  }
  EXPECT_GT(store.traces_evicted(), 0);
  EXPECT_TRUE(store.trace_info("r0")->evicted);
  const std::string last = "r" + std::to_string(3 * fitted - 1);
  EXPECT_FALSE(store.trace_info(last)->evicted);
  EXPECT_TRUE(read_trace(store, last, &scenario) == result.trace);
  EXPECT_EQ(store.retained_trace_bytes(), summed_trace_bytes(db()));
  // A write larger than the whole cap: once nothing is left to evict the retry cannot help,
  // and it fails full() as without a retention.
  const std::string big(2u << 20, 'x');
  try {
    store.insert("huge", std::nullopt, "{\"pad\":\"" + big + "\"}", std::nullopt, "c",
                 std::nullopt, kUnlimitedQueue);
    ADD_FAILURE() << "a 2 MiB job fitted into 1 MiB";
  } catch (const StoreError& e) {
    EXPECT_TRUE(e.full()) << e.what();
  }
  EXPECT_EQ(store.retained_trace_bytes(), 0);  // it evicted every trace trying
}

TEST_F(JobStoreTest, UnfinishedJobsCannotBeRemoved) {
  SqliteStore store(db());
  add(store, "a");
  EXPECT_FALSE(store.remove("a"));
  testing::claim_next(store, "a");
  EXPECT_FALSE(store.remove("a"));
  EXPECT_TRUE(store.find("a"));
}

TEST_F(JobStoreTest, CountsEveryStatus) {
  SqliteStore store(db());
  add(store, "a");
  add(store, "b");
  testing::claim_next(store, "a");
  const auto counts = store.count_by_status();
  EXPECT_EQ(counts.size(), 5u);
  EXPECT_EQ(counts.at(kQueued), 1);
  EXPECT_EQ(counts.at(kRunning), 1);
  EXPECT_EQ(counts.at(kSucceeded), 0);
}

}  // namespace
}  // namespace smcsim::server
