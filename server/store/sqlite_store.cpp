#include "store/sqlite_store.hpp"

#include "build_info.hpp"

#include <algorithm>
#include <array>
#include <cstring>
#include <span>
#include <utility>

#include "log.hpp"

namespace smcsim::server {
namespace {

// Forward-only migrations; index i brings user_version i to i + 1.
constexpr const char* kMigrations[] = {
    R"sql(
CREATE TABLE jobs (
  seq             INTEGER PRIMARY KEY AUTOINCREMENT,
  id              TEXT NOT NULL UNIQUE,
  name            TEXT,
  status          TEXT NOT NULL
                  CHECK (status IN ('queued', 'running', 'succeeded', 'failed', 'canceled')),
  spec            TEXT NOT NULL,
  idempotency_key TEXT UNIQUE,
  created_at      TEXT NOT NULL,
  started_at      TEXT,
  finished_at     TEXT,
  metrics         TEXT,
  bounds          TEXT,
  error           TEXT,
  samples         INTEGER NOT NULL DEFAULT 0
);
CREATE INDEX jobs_by_status ON jobs (status, seq);
-- One float64 (native little-endian) BLOB per channel: 5001 samples x 17 channels ~ 680 kB.
CREATE TABLE trace_channels (
  job_seq INTEGER NOT NULL REFERENCES jobs (seq) ON DELETE CASCADE,
  channel TEXT NOT NULL,
  data    BLOB NOT NULL,
  PRIMARY KEY (job_seq, channel)
);
)sql",
    R"sql(
CREATE TABLE sweeps (
  seq         INTEGER PRIMARY KEY AUTOINCREMENT,
  id          TEXT NOT NULL UNIQUE,
  name        TEXT,
  mode        TEXT NOT NULL CHECK (mode IN ('grid', 'random', 'search')),
  status      TEXT NOT NULL
              CHECK (status IN ('queued', 'running', 'succeeded', 'failed', 'canceled')),
  spec        TEXT NOT NULL,
  idempotency_key TEXT UNIQUE,
  total       INTEGER NOT NULL,
  created_at  TEXT NOT NULL,
  started_at  TEXT,
  finished_at TEXT,
  result      TEXT,
  error       TEXT
);
CREATE INDEX sweeps_by_status ON sweeps (status, seq);
-- Metrics only: a point's trace is simulated again when asked for (the core is deterministic).
CREATE TABLE sweep_points (
  sweep_seq INTEGER NOT NULL REFERENCES sweeps (seq) ON DELETE CASCADE,
  n         INTEGER NOT NULL,
  vals      TEXT NOT NULL,
  status    TEXT NOT NULL
            CHECK (status IN ('queued', 'running', 'succeeded', 'failed', 'canceled')),
  metrics   TEXT,
  error     TEXT,
  PRIMARY KEY (sweep_seq, n)
) WITHOUT ROWID;
CREATE INDEX sweep_points_by_status ON sweep_points (sweep_seq, status, n);
)sql",
    // Version 3: optimize mode. SQLite cannot alter a CHECK constraint, so the sweeps table is
    // rebuilt (SQLite's documented procedure; migrate() turns foreign keys off around it so
    // that dropping the old table does not cascade to the points). A study's point keeps the
    // metrics of each robust sample.
    R"sql(
CREATE TABLE sweeps_v3 (
  seq         INTEGER PRIMARY KEY AUTOINCREMENT,
  id          TEXT NOT NULL UNIQUE,
  name        TEXT,
  mode        TEXT NOT NULL CHECK (mode IN ('grid', 'random', 'search', 'optimize')),
  status      TEXT NOT NULL
              CHECK (status IN ('queued', 'running', 'succeeded', 'failed', 'canceled')),
  spec        TEXT NOT NULL,
  idempotency_key TEXT UNIQUE,
  total       INTEGER NOT NULL,
  created_at  TEXT NOT NULL,
  started_at  TEXT,
  finished_at TEXT,
  result      TEXT,
  error       TEXT
);
INSERT INTO sweeps_v3 (seq, id, name, mode, status, spec, idempotency_key, total, created_at,
                       started_at, finished_at, result, error)
  SELECT seq, id, name, mode, status, spec, idempotency_key, total, created_at, started_at,
         finished_at, result, error FROM sweeps;
DROP TABLE sweeps;
ALTER TABLE sweeps_v3 RENAME TO sweeps;
CREATE INDEX sweeps_by_status ON sweeps (status, seq);
ALTER TABLE sweep_points ADD COLUMN samples TEXT;
)sql",
    // Version 4: traces in the codec's blocks (store/trace_codec.hpp), a seventh of the bytes.
    // migrate() re-encodes every trace of trace_channels (self-contained: a migration does not
    // interpret job specs) and then drops that table. `software` is the version that simulated
    // a job, NULL for jobs from before this column. An evicted trace (--trace-retention) has
    // no blocks left but keeps its header, whose checksum a re-simulation is checked against.
    R"sql(
CREATE TABLE traces (
  job_seq  INTEGER PRIMARY KEY REFERENCES jobs (seq) ON DELETE CASCADE,
  header   BLOB NOT NULL,
  complete INTEGER NOT NULL,
  bytes    INTEGER NOT NULL,
  evicted  INTEGER NOT NULL DEFAULT 0
);
-- The traces still held in full, oldest first: what --trace-retention evicts next.
CREATE INDEX traces_held ON traces (job_seq) WHERE evicted = 0;
CREATE TABLE trace_blocks (
  job_seq INTEGER NOT NULL REFERENCES traces (job_seq) ON DELETE CASCADE,
  block   INTEGER NOT NULL,
  data    BLOB NOT NULL,
  PRIMARY KEY (job_seq, block)
);
ALTER TABLE jobs ADD COLUMN software TEXT;
)sql",
    // Version 5: `software_commit`, the git commit of the build that simulated a job beside its
    // version (NULL for jobs from before this column). reaching_time is the time from which
    // ||s|| stays within the threshold (it was the first time it got there). What older releases
    // stored under that name is kept as first_reach_time, and reaching_time is dropped: the metrics
    // cannot say when a run settled. A study point's per-sample metrics (`samples`) keep the old
    // key.
    R"sql(
ALTER TABLE jobs ADD COLUMN software_commit TEXT;
UPDATE jobs SET metrics = json_remove(json_set(metrics, '$.first_reach_time',
                                               json_extract(metrics, '$.reaching_time')),
                                      '$.reaching_time')
  WHERE json_valid(metrics) AND json_type(metrics, '$.reaching_time') IS NOT NULL
    AND json_type(metrics, '$.first_reach_time') IS NULL;
UPDATE sweep_points SET metrics = json_remove(json_set(metrics, '$.first_reach_time',
                                                       json_extract(metrics, '$.reaching_time')),
                                              '$.reaching_time')
  WHERE json_valid(metrics) AND json_type(metrics, '$.reaching_time') IS NOT NULL
    AND json_type(metrics, '$.first_reach_time') IS NULL;
)sql",
    // Version 6: the queue's claims are leases (Store): a job's and a point's attempt (the
    // claim token a result must carry) and lease deadline (ms since the Unix epoch); a job's
    // loop shape (claim_jobs() pairs two of one shape) and a cancel asked of its running node.
    R"sql(
ALTER TABLE jobs ADD COLUMN shape TEXT;
ALTER TABLE jobs ADD COLUMN attempt INTEGER NOT NULL DEFAULT 0;
ALTER TABLE jobs ADD COLUMN lease_until INTEGER;
ALTER TABLE jobs ADD COLUMN cancel_requested INTEGER NOT NULL DEFAULT 0;
ALTER TABLE sweep_points ADD COLUMN attempt INTEGER NOT NULL DEFAULT 0;
ALTER TABLE sweep_points ADD COLUMN lease_until INTEGER;
)sql",
};
constexpr int kMigrationCount = static_cast<int>(std::size(kMigrations));
// Traces evicted in one transaction at most: a large eviction (a retention lowered on a big
// database) commits as it goes rather than holding the write lock throughout.
constexpr std::int64_t kEvictBatch = 64;
// What a full database frees beyond the bytes a write needs: the pages of a B-tree cell and
// of the job row change too.
constexpr std::int64_t kRoomSlack = 64 * 1024;
static_assert(kMigrationCount == SqliteStore::kSchemaVersion);

constexpr const char* kColumns =
    "seq, id, name, status, spec, idempotency_key, created_at, started_at, finished_at, "
    "metrics, bounds, error, samples, software, software_commit";

// The statements of a job's path (POST, claim, finish, GET), prepared once per connection: a
// prepare cost about 0.6 M instructions a paper job, 3 % of running and storing it.
const std::string kSelectById = std::string("SELECT ") + kColumns + " FROM jobs WHERE id = ?";
const std::string kSelectByKey =
    std::string("SELECT ") + kColumns + " FROM jobs WHERE idempotency_key = ?";
// The job an insert finds there already: its own id (a retry) or its key (a NULL key matches
// none), as smcsim_admit_job does on PostgreSQL.
const std::string kSelectByIdOrKey =
    std::string("SELECT ") + kColumns + " FROM jobs WHERE id = ?1 OR idempotency_key = ?2";
constexpr const char* kCountQueued = "SELECT COUNT(*) FROM jobs WHERE status = 'queued'";
constexpr const char* kInsertJob =
    "INSERT INTO jobs (id, name, status, spec, idempotency_key, created_at, shape) "
    "VALUES (?, ?, 'queued', ?, ?, ?, ?)";
// The oldest queued job, and the next when ?3 is 2 and it has the first's shape; one statement,
// so one implicit transaction.
constexpr const char* kClaimJobs =
    "WITH head AS (SELECT seq, shape FROM jobs WHERE status = 'queued' ORDER BY seq LIMIT ?3) "
    "UPDATE jobs SET status = 'running', started_at = ?1, attempt = attempt + 1, "
    "lease_until = ?2, cancel_requested = 0 WHERE seq IN (SELECT seq FROM head "
    "WHERE seq = (SELECT MIN(seq) FROM head) OR (shape IS NOT NULL AND shape = "
    "(SELECT shape FROM head ORDER BY seq LIMIT 1))) RETURNING seq, id, attempt";
constexpr const char* kFinishJob =
    "UPDATE jobs SET status = ?, finished_at = ?, metrics = ?, bounds = ?, error = ?, "
    "samples = ?, software = ?, software_commit = ?, lease_until = NULL "
    "WHERE id = ? AND status = 'running' AND attempt = ? RETURNING seq";
constexpr const char* kHeldTrace = "SELECT bytes FROM traces WHERE job_seq = ? AND evicted = 0";
constexpr const char* kInsertTraceHead =
    "INSERT OR REPLACE INTO traces (job_seq, header, complete, bytes) VALUES (?, ?, ?, ?)";
constexpr const char* kInsertTraceBlock =
    "INSERT INTO trace_blocks (job_seq, block, data) VALUES (?, ?, ?)";
constexpr const char* kSelectTraceBlock =
    "SELECT data FROM trace_blocks WHERE job_seq = ? AND block = ?";

JobRecord read_record(const Statement& s) {
  JobRecord r;
  r.seq = s.column_int(0);
  r.id = s.column_text(1);
  r.name = s.column_optional_text(2);
  r.status = s.column_text(3);
  r.spec = s.column_text(4);
  r.idempotency_key = s.column_optional_text(5);
  r.created_at = s.column_text(6);
  r.started_at = s.column_optional_text(7);
  r.finished_at = s.column_optional_text(8);
  r.metrics = s.column_optional_text(9);
  r.bounds = s.column_optional_text(10);
  r.error = s.column_optional_text(11);
  r.samples = s.column_int(12);
  r.software = s.column_optional_text(13);
  r.software_commit = s.column_optional_text(14);
  return r;
}

void insert_trace(StatementCache& statements, std::int64_t job_seq, const EncodedTrace& trace,
                  bool complete) {
  StatementCache::Lease head = statements.get(kInsertTraceHead);
  const std::string header = trace.header.serialize();
  head->bind(1, job_seq).bind_blob(2, header.data(), header.size());
  head->bind(3, static_cast<std::int64_t>(complete ? 1 : 0));
  head->bind(4, static_cast<std::int64_t>(trace.bytes()));
  head->step();
  StatementCache::Lease lease = statements.get(kInsertTraceBlock);
  Statement& put = *lease;
  for (std::size_t b = 0; b < trace.blocks.size(); ++b) {
    put.reset();
    put.bind(1, job_seq).bind(2, static_cast<std::int64_t>(b));
    put.bind_blob(3, trace.blocks[b].data(), trace.blocks[b].size());
    put.step();
  }
}

// Schema 3 -> 4: each trace_channels trace (17 float64 BLOBs) re-encoded, then the table gone.
void convert_schema3_traces(Database& db) {
  StatementCache statements(db);
  std::vector<std::int64_t> seqs;
  {
    Statement list(db, "SELECT DISTINCT job_seq FROM trace_channels ORDER BY job_seq");
    while (list.step()) seqs.push_back(list.column_int(0));
  }
  Statement read(db, "SELECT channel, data FROM trace_channels WHERE job_seq = ?");
  for (const std::int64_t seq : seqs) {
    // Schema 3 stored the 17 channels of the ideal loop, the only one there was.
    std::array<std::vector<double>, kIdealChannelCount> columns;
    std::array<bool, kIdealChannelCount> found{};
    read.reset();
    read.bind(1, seq);
    while (read.step()) {
      const std::string name = read.column_text(0);
      const auto at = std::find(kChannelNames.begin(), kChannelNames.end(), name);
      if (at == kChannelNames.end()) continue;
      const auto c = static_cast<std::size_t>(at - kChannelNames.begin());
      if (c >= kIdealChannelCount) continue;
      const std::string_view blob = read.column_blob(1);
      columns[c].resize(blob.size() / sizeof(double));
      if (!columns[c].empty()) std::memcpy(columns[c].data(), blob.data(), blob.size());
      found[c] = true;
    }
    if (std::find(found.begin(), found.end(), false) != found.end()) {
      throw StoreError("schema migration 4: the trace of job " + std::to_string(seq) +
                       " lacks a channel");
    }
    insert_trace(statements, seq, encode_trace(Trace::from_columns(columns), nullptr), true);
  }
  db.exec("DROP TABLE trace_channels");
}

}  // namespace

SqliteStore::SqliteStore(const std::string& path, std::uint64_t max_bytes,
                         std::optional<std::int64_t> trace_retention_bytes,
                         std::chrono::milliseconds lease)
    : db_(path),
      read_db_(path),
      retention_(trace_retention_bytes),
      lease_(lease),
      checkpointer_(path, db_) {
  migrate();
  read_db_.exec("PRAGMA query_only = 1");
  db_.limit_size(max_bytes);
  {
    // The one SUM: from here on the total is kept as traces are stored, evicted and deleted.
    std::lock_guard lock(mutex_);
    Statement sum(db_, "SELECT COALESCE(SUM(bytes), 0) FROM traces WHERE evicted = 0");
    sum.step();
    retained_bytes_ = sum.column_int(0);
  }
  if (retention_) {
    const std::int64_t n = evict_traces_over(*retention_);
    if (n > 0) {
      log_line("trace retention: evicted the traces of the " + std::to_string(n) +
               " oldest jobs at open (" + std::to_string(retained_bytes_.load()) +
               " bytes of traces held)");
    }
  }
}

void SqliteStore::migrate() {
  std::lock_guard lock(mutex_);
  // Its own scope: a statement left open keeps the tables locked for the migrations.
  const int current = [this] {
    Statement version(db_, "PRAGMA user_version");
    version.step();
    return static_cast<int>(version.column_int(0));
  }();
  if (current > kSchemaVersion) {
    throw StoreError("database schema version " + std::to_string(current) +
                     " is newer than this smcsim understands (" + std::to_string(kSchemaVersion) +
                     ")");
  }
  // Foreign keys cannot be switched inside a transaction; off, a table rebuild does not
  // cascade. foreign_key_check proves the rebuild kept every reference.
  db_.exec("PRAGMA foreign_keys=OFF");
  for (int v = current; v < kMigrationCount; ++v) {
    Transaction tx(db_);
    db_.exec(kMigrations[v]);
    if (v + 1 == 4) convert_schema3_traces(db_);
    db_.exec("PRAGMA user_version = " + std::to_string(v + 1));
    {
      Statement check(db_, "PRAGMA foreign_key_check");
      if (check.step()) {
        throw StoreError("schema migration " + std::to_string(v + 1) + " broke a reference");
      }
    }
    tx.commit();
  }
  db_.exec("PRAGMA foreign_keys=ON");
}

std::optional<JobRecord> SqliteStore::insert(const std::string& id,
                                             const std::optional<std::string>& name,
                                             const std::string& spec,
                                             const std::optional<std::string>& idempotency_key,
                                             const std::string& created_at,
                                             const std::optional<std::string>& shape,
                                             std::int64_t queue_limit) {
  std::lock_guard lock(mutex_);
  try {
    return insert_locked(id, name, spec, idempotency_key, created_at, shape, queue_limit);
  } catch (const StoreError& e) {
    // The failed transaction has rolled back by now.
    if (!e.full() || !make_room_locked(2 * static_cast<std::int64_t>(spec.size()) + kRoomSlack)) {
      throw;
    }
  }
  return insert_locked(id, name, spec, idempotency_key, created_at, shape, queue_limit);
}

std::optional<JobRecord> SqliteStore::insert_locked(
    const std::string& id, const std::optional<std::string>& name, const std::string& spec,
    const std::optional<std::string>& idempotency_key, const std::string& created_at,
    const std::optional<std::string>& shape, std::int64_t queue_limit) {
  // BEGIN IMMEDIATE holds the database's write lock from here to the commit: the count below
  // is the queue this insert joins, whatever else writes.
  Transaction tx(db_, statements_);
  {
    StatementCache::Lease existing = statements_.get(kSelectByIdOrKey.c_str());
    existing->bind(1, id);
    existing->bind_optional(2, idempotency_key);
    if (existing->step()) return read_record(*existing);
  }
  {
    StatementCache::Lease count = statements_.get(kCountQueued);
    count->step();
    if (count->column_int(0) >= queue_limit) return std::nullopt;
  }
  {
    StatementCache::Lease s = statements_.get(kInsertJob);
    s->bind(1, id);
    s->bind_optional(2, name);
    s->bind(3, spec);
    s->bind_optional(4, idempotency_key);
    s->bind(5, created_at);
    s->bind_optional(6, shape);
    s->step();
  }
  JobRecord record;
  {
    StatementCache::Lease back = statements_.get(kSelectById.c_str());
    back->bind(1, id);
    back->step();
    record = read_record(*back);
  }
  tx.commit();  // durable (WAL) before the caller answers 202
  return record;
}

std::optional<JobRecord> SqliteStore::find(const std::string& id) {
  std::lock_guard lock(read_mutex_);
  StatementCache::Lease s = read_statements_.get(kSelectById.c_str());
  s->bind(1, id);
  if (!s->step()) return std::nullopt;
  return read_record(*s);
}

std::optional<JobRecord> SqliteStore::find_by_key(const std::string& idempotency_key) {
  std::lock_guard lock(read_mutex_);
  StatementCache::Lease s = read_statements_.get(kSelectByKey.c_str());
  s->bind(1, idempotency_key);
  if (!s->step()) return std::nullopt;
  return read_record(*s);
}

std::vector<JobRecord> SqliteStore::list(const std::optional<std::string>& status, int limit,
                                      std::optional<std::int64_t> before_seq) {
  std::lock_guard lock(read_mutex_);
  Statement s(read_db_, std::string("SELECT ") + kColumns +
                            " FROM jobs WHERE (?1 IS NULL OR status = ?1) AND seq < ?2"
                            " ORDER BY seq DESC LIMIT ?3");
  s.bind_optional(1, status);
  s.bind(2, before_seq.value_or(INT64_MAX));
  s.bind(3, static_cast<std::int64_t>(limit));
  std::vector<JobRecord> out;
  while (s.step()) out.push_back(read_record(s));
  return out;
}

namespace {

// The lease clock: ms since the Unix epoch, this process's (one process owns the file).
std::int64_t now_ms() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

}  // namespace

std::int64_t SqliteStore::lease_deadline() const {
  return now_ms() + lease_.count();
}

std::vector<JobClaim> SqliteStore::claim_jobs(const std::string& started_at, int limit) {
  std::lock_guard lock(mutex_);
  StatementCache::Lease s = statements_.get(kClaimJobs);
  s->bind(1, started_at).bind(2, lease_deadline()).bind(3, static_cast<std::int64_t>(limit));
  std::vector<std::pair<std::int64_t, JobClaim>> claimed;
  while (s->step()) claimed.push_back({s->column_int(0), {s->column_text(1), s->column_int(2)}});
  // RETURNING gives the rows in no promised order.
  std::sort(claimed.begin(), claimed.end(),
            [](const auto& a, const auto& b) { return a.first < b.first; });
  std::vector<JobClaim> jobs;
  for (auto& [seq, claim] : claimed) jobs.push_back(std::move(claim));
  return jobs;
}

bool SqliteStore::cancel_queued(const std::string& id, const std::string& finished_at) {
  std::lock_guard lock(mutex_);
  Statement s(db_,
              "UPDATE jobs SET status = 'canceled', finished_at = ? "
              "WHERE id = ? AND status = 'queued'");
  s.bind(1, finished_at).bind(2, id);
  s.step();
  return db_.changes() == 1;
}

bool SqliteStore::request_cancel(const std::string& id) {
  std::lock_guard lock(mutex_);
  Statement s(db_, "UPDATE jobs SET cancel_requested = 1 WHERE id = ? AND status = 'running'");
  s.bind(1, id);
  s.step();
  return db_.changes() == 1;
}

void SqliteStore::requeue(const std::string& id, std::int64_t attempt) {
  std::lock_guard lock(mutex_);
  Statement s(db_,
              "UPDATE jobs SET status = 'queued', started_at = NULL, lease_until = NULL "
              "WHERE id = ? AND status = 'running' AND attempt = ?");
  s.bind(1, id).bind(2, attempt);
  s.step();
}

// The watcher calls these every 200 ms to 3.3 s for as long as the server runs: prepared once
// (a prepare allocates, and under ASan every freed byte waits in its quarantine), and without
// an explicit transaction (each statement is its own; nothing needs them together).
HeldWork SqliteStore::renew_leases(const HeldWork& held) {
  static constexpr const char* kRenewJob =
      "UPDATE jobs SET lease_until = ? WHERE id = ? AND status = 'running' AND attempt = ?";
  static constexpr const char* kRenewPoint =
      "UPDATE sweep_points SET lease_until = ? WHERE sweep_seq = "
      "(SELECT seq FROM sweeps WHERE id = ?) AND n = ? AND status = 'running' AND attempt = ?";
  std::lock_guard lock(mutex_);
  HeldWork lost;
  const std::int64_t until = lease_deadline();
  for (const JobClaim& c : held.jobs) {
    StatementCache::Lease job = statements_.get(kRenewJob);
    job->bind(1, until).bind(2, c.id).bind(3, c.attempt);
    job->step();
    if (db_.changes() != 1) lost.jobs.push_back(c);
  }
  for (const PointClaim& c : held.points) {
    StatementCache::Lease point = statements_.get(kRenewPoint);
    point->bind(1, until).bind(2, c.sweep_id).bind(3, c.n).bind(4, c.attempt);
    point->step();
    if (db_.changes() != 1) lost.points.push_back(c);
  }
  return lost;
}

HeldWork SqliteStore::stop_requests(const HeldWork& held) {
  static constexpr const char* kJobHeld =
      "SELECT 1 FROM jobs WHERE id = ? AND status = 'running' AND attempt = ? "
      "AND cancel_requested = 0";
  static constexpr const char* kPointHeld =
      "SELECT 1 FROM sweep_points p JOIN sweeps w ON w.seq = p.sweep_seq "
      "WHERE w.id = ? AND p.n = ? AND p.status = 'running' AND p.attempt = ? "
      "AND w.status IN ('queued', 'running')";
  std::lock_guard lock(read_mutex_);
  HeldWork stop;
  for (const JobClaim& c : held.jobs) {
    StatementCache::Lease job = read_statements_.get(kJobHeld);
    job->bind(1, c.id).bind(2, c.attempt);
    if (!job->step()) stop.jobs.push_back(c);
  }
  for (const PointClaim& c : held.points) {
    StatementCache::Lease point = read_statements_.get(kPointHeld);
    point->bind(1, c.sweep_id).bind(2, c.n).bind(3, c.attempt);
    if (!point->step()) stop.points.push_back(c);
  }
  return stop;
}

std::int64_t SqliteStore::reap_expired() {
  static constexpr const char* kReapJobs =
      "UPDATE jobs SET status = 'queued', started_at = NULL, lease_until = NULL "
      "WHERE status = 'running' AND lease_until < ?";
  static constexpr const char* kReapPoints =
      "UPDATE sweep_points SET status = 'queued', lease_until = NULL "
      "WHERE status = 'running' AND lease_until < ? AND sweep_seq IN "
      "(SELECT seq FROM sweeps WHERE status IN ('queued', 'running'))";
  std::lock_guard lock(mutex_);
  const std::int64_t now = now_ms();
  std::int64_t reaped = 0;
  for (const char* sql : {kReapJobs, kReapPoints}) {
    StatementCache::Lease s = statements_.get(sql);
    s->bind(1, now);
    s->step();
    reaped += db_.changes();
  }
  return reaped;
}

std::int64_t SqliteStore::count_queued() {
  std::lock_guard lock(read_mutex_);
  StatementCache::Lease s = read_statements_.get(kCountQueued);
  s->step();
  return s->column_int(0);
}

bool SqliteStore::finish(const std::string& id, const JobOutcome& outcome) {
  std::lock_guard lock(mutex_);
  bool stored = false;
  try {
    stored = finish_locked(id, outcome);
  } catch (const StoreError& e) {
    const std::int64_t bytes = outcome.trace ? static_cast<std::int64_t>(outcome.trace->bytes()) : 0;
    if (!e.full() || !make_room_locked(2 * bytes + kRoomSlack)) throw;
    log_line("job " + id + ": the database is full; evicted the oldest traces to store it");
    stored = finish_locked(id, outcome);
  }
  if (retention_ && retained_bytes_ > *retention_) {
    try {
      evict_locked(*retention_);
    } catch (const std::exception& e) {
      // The job is stored; the next finish tries again.
      log_line(std::string("trace retention: eviction failed: ") + e.what());
    }
  }
  return stored;
}

bool SqliteStore::finish_locked(const std::string& id, const JobOutcome& outcome) {
  Transaction tx(db_, statements_);
  StatementCache::Lease lease = statements_.get(kFinishJob);
  Statement& s = *lease;
  s.bind(1, outcome.status).bind(2, outcome.finished_at);
  s.bind_optional(3, outcome.metrics);
  s.bind_optional(4, outcome.bounds);
  s.bind_optional(5, outcome.error);
  s.bind(6, outcome.trace ? outcome.trace->header.samples : std::int64_t{0});
  s.bind(7, software_version());
  s.bind(8, software_commit());
  s.bind(9, id);
  s.bind(10, outcome.attempt);
  if (!s.step()) return false;  // not running under this claim (fenced), or deleted
  const std::int64_t seq = s.column_int(0);
  while (s.step()) {
  }
  std::int64_t added = 0;
  if (outcome.trace) {
    // A trace stored before for this job (none in practice: a job finishes once) is replaced.
    {
      StatementCache::Lease before = statements_.get(kHeldTrace);
      before->bind(1, seq);
      if (before->step()) added -= before->column_int(0);
    }
    insert_trace(statements_, seq, *outcome.trace, outcome.trace_complete);
    added += static_cast<std::int64_t>(outcome.trace->bytes());
  }
  tx.commit();
  retained_bytes_ += added;
  return true;
}

std::int64_t SqliteStore::evict_traces_over(std::int64_t cap_bytes) {
  std::lock_guard lock(mutex_);
  return evict_locked(cap_bytes);
}

std::int64_t SqliteStore::evict_locked(std::int64_t target_bytes) {
  std::int64_t total = 0;
  while (retained_bytes_ > target_bytes) {
    std::vector<std::pair<std::int64_t, std::int64_t>> oldest;  // job_seq, bytes
    std::int64_t freed = 0;
    std::int64_t evicted = 0;
    {
      Transaction tx(db_, statements_);
      {
        Statement pick(db_,
                       "SELECT job_seq, bytes FROM traces WHERE evicted = 0 "
                       "ORDER BY job_seq LIMIT ?");
        pick.bind(1, kEvictBatch);
        while (pick.step()) oldest.emplace_back(pick.column_int(0), pick.column_int(1));
      }
      if (oldest.empty()) {
        retained_bytes_ = 0;  // nothing is held: the total agrees
        break;
      }
      Statement drop(db_, "DELETE FROM trace_blocks WHERE job_seq = ?");
      Statement mark(db_, "UPDATE traces SET evicted = 1 WHERE job_seq = ?");
      for (const auto& [seq, bytes] : oldest) {
        if (retained_bytes_ - freed <= target_bytes) break;
        drop.reset();
        drop.bind(1, seq);
        drop.step();
        mark.reset();
        mark.bind(1, seq);
        mark.step();
        freed += bytes;
        ++evicted;
      }
      tx.commit();
    }
    retained_bytes_ -= freed;
    evicted_count_ += evicted;
    total += evicted;
  }
  return total;
}

bool SqliteStore::make_room_locked(std::int64_t bytes) {
  if (!retention_) return false;
  return evict_locked(std::max<std::int64_t>(0, retained_bytes_ - bytes)) > 0;
}

bool SqliteStore::remove(const std::string& id) {
  std::lock_guard lock(mutex_);
  Transaction tx(db_, statements_);
  std::int64_t held = 0;
  {
    Statement trace(db_,
                    "SELECT t.bytes FROM traces t JOIN jobs j ON j.seq = t.job_seq "
                    "WHERE j.id = ? AND t.evicted = 0");
    trace.bind(1, id);
    if (trace.step()) held = trace.column_int(0);
  }
  Statement s(db_,
              "DELETE FROM jobs WHERE id = ? AND status IN ('succeeded', 'failed', 'canceled')");
  s.bind(1, id);
  s.step();
  const bool removed = db_.changes() == 1;
  tx.commit();
  if (removed) retained_bytes_ -= held;
  return removed;
}

std::int64_t SqliteStore::recover() {
  std::lock_guard lock(mutex_);
  // One process owns the file: whatever is running was left by a process that is gone.
  db_.exec(
      "UPDATE jobs SET status = 'queued', started_at = NULL, lease_until = NULL "
      "WHERE status = 'running'");
  return db_.changes();
}

std::map<std::string, std::int64_t> SqliteStore::count_by_status() {
  std::lock_guard lock(read_mutex_);
  std::map<std::string, std::int64_t> counts = zero_status_counts();
  Statement s(read_db_, "SELECT status, COUNT(*) FROM jobs GROUP BY status");
  while (s.step()) counts[s.column_text(0)] = s.column_int(1);
  return counts;
}

std::optional<TraceInfo> SqliteStore::trace_info(const std::string& id) {
  std::lock_guard lock(read_mutex_);
  Statement s(read_db_,
              "SELECT t.job_seq, t.header, t.complete, t.bytes, t.evicted FROM traces t "
              "JOIN jobs j ON j.seq = t.job_seq WHERE j.id = ?");
  s.bind(1, id);
  if (!s.step()) return std::nullopt;
  TraceInfo info;
  info.job_seq = s.column_int(0);
  info.header = TraceHeader::parse(s.column_blob(1));
  info.complete = s.column_int(2) != 0;
  info.bytes = s.column_int(3);
  info.evicted = s.column_int(4) != 0;
  return info;
}

std::optional<std::string> SqliteStore::trace_block(std::int64_t job_seq, std::int64_t block) {
  std::lock_guard lock(read_mutex_);
  StatementCache::Lease s = read_statements_.get(kSelectTraceBlock);
  s->bind(1, job_seq).bind(2, block);
  if (!s->step()) return std::nullopt;
  return std::string(s->column_blob(0));
}

bool SqliteStore::healthy() {
  std::lock_guard lock(read_mutex_);
  Statement s(read_db_, "SELECT 1");
  return s.step() && s.column_int(0) == 1;
}

}  // namespace smcsim::server
