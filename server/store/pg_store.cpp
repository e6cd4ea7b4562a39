#include "store/pg_store.hpp"

#include <algorithm>
#include <thread>

#include "build_info.hpp"
#include "log.hpp"

namespace smcsim::server {
namespace {

// Forward-only migrations; index i brings version i to i + 1. Schema 1 is SQLite's schema 5 in
// PostgreSQL's types. JSON stays text: jsonb would reorder a spec's keys, which are served as
// they were given.
constexpr const char* kMigrations[] = {
    R"sql(
CREATE TABLE jobs (
  seq             BIGINT GENERATED ALWAYS AS IDENTITY PRIMARY KEY,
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
  samples         BIGINT NOT NULL DEFAULT 0,
  software        TEXT,
  software_commit TEXT
);
CREATE INDEX jobs_by_status ON jobs (status, seq);
CREATE TABLE traces (
  job_seq  BIGINT PRIMARY KEY REFERENCES jobs (seq) ON DELETE CASCADE,
  header   BYTEA NOT NULL,
  complete BOOLEAN NOT NULL,
  bytes    BIGINT NOT NULL,
  evicted  BOOLEAN NOT NULL DEFAULT false
);
CREATE INDEX traces_held ON traces (job_seq) WHERE NOT evicted;
CREATE TABLE trace_blocks (
  job_seq BIGINT NOT NULL REFERENCES traces (job_seq) ON DELETE CASCADE,
  block   BIGINT NOT NULL,
  data    BYTEA NOT NULL,
  PRIMARY KEY (job_seq, block)
);
-- The blocks are zstd frames already: PostgreSQL's own compression (pglz) would only cost time.
ALTER TABLE trace_blocks ALTER COLUMN data SET STORAGE EXTERNAL;
CREATE TABLE sweeps (
  seq             BIGINT GENERATED ALWAYS AS IDENTITY PRIMARY KEY,
  id              TEXT NOT NULL UNIQUE,
  name            TEXT,
  mode            TEXT NOT NULL CHECK (mode IN ('grid', 'random', 'search', 'optimize')),
  status          TEXT NOT NULL
                  CHECK (status IN ('queued', 'running', 'succeeded', 'failed', 'canceled')),
  spec            TEXT NOT NULL,
  idempotency_key TEXT UNIQUE,
  total           BIGINT NOT NULL,
  created_at      TEXT NOT NULL,
  started_at      TEXT,
  finished_at     TEXT,
  result          TEXT,
  error           TEXT
);
CREATE INDEX sweeps_by_status ON sweeps (status, seq);
CREATE TABLE sweep_points (
  sweep_seq BIGINT NOT NULL REFERENCES sweeps (seq) ON DELETE CASCADE,
  n         BIGINT NOT NULL,
  vals      TEXT NOT NULL,
  status    TEXT NOT NULL
            CHECK (status IN ('queued', 'running', 'succeeded', 'failed', 'canceled')),
  metrics   TEXT,
  error     TEXT,
  samples   TEXT,
  PRIMARY KEY (sweep_seq, n)
);
CREATE INDEX sweep_points_by_status ON sweep_points (sweep_seq, status, n);
)sql",
    // Version 2: a point's claim token (PgStore::claim_point), so that a claim retried after
    // a lost connection finds the point it took.
    R"sql(
ALTER TABLE sweep_points ADD COLUMN claim TEXT;
CREATE INDEX sweep_points_by_claim ON sweep_points (claim) WHERE status = 'running';
)sql",
};
constexpr int kMigrationCount = static_cast<int>(std::size(kMigrations));
static_assert(kMigrationCount == PgStore::kSchemaVersion);

// Advisory lock keys (any 64-bit numbers, "smcsim" in ASCII and a counter, one per use: a
// session holding one key would wait forever for itself on a transaction lock of the same key):
// the migration's and an eviction's, held for their transaction; the serving node's, held for
// its session.
constexpr std::int64_t kMigrationLock = 0x736d6373696d0001;
constexpr std::int64_t kNodeLock = 0x736d6373696d0002;
constexpr std::int64_t kEvictionLock = 0x736d6373696d0003;
// How long a node waits for the previous one's session to end (a server killed and started
// again: PostgreSQL ends the dead client's session once it sees the socket close).
constexpr auto kNodeLockWait = std::chrono::seconds(15);
constexpr std::int64_t kEvictBatch = 64;

constexpr const char* kColumns =
    "seq, id, name, status, spec, idempotency_key, created_at, started_at, finished_at, "
    "metrics, bounds, error, samples, software, software_commit";
const std::string kSelectById = std::string("SELECT ") + kColumns + " FROM jobs WHERE id = $1";
const std::string kSelectByKey =
    std::string("SELECT ") + kColumns + " FROM jobs WHERE idempotency_key = $1";

JobRecord read_record(const PgResult& r, int row) {
  JobRecord j;
  j.seq = r.int64(row, 0);
  j.id = r.text(row, 1);
  j.name = r.optional_text(row, 2);
  j.status = r.text(row, 3);
  j.spec = r.text(row, 4);
  j.idempotency_key = r.optional_text(row, 5);
  j.created_at = r.text(row, 6);
  j.started_at = r.optional_text(row, 7);
  j.finished_at = r.optional_text(row, 8);
  j.metrics = r.optional_text(row, 9);
  j.bounds = r.optional_text(row, 10);
  j.error = r.optional_text(row, 11);
  j.samples = r.int64(row, 12);
  j.software = r.optional_text(row, 13);
  j.software_commit = r.optional_text(row, 14);
  return j;
}

std::optional<JobRecord> first_record(const PgResult& r) {
  if (r.rows() == 0) return std::nullopt;
  return read_record(r, 0);
}

}  // namespace

PgStore::PgStore(const std::string& url, std::optional<std::int64_t> trace_retention_bytes)
    : pool_(url, kMaxConnections),
      owner_(std::make_unique<PgConnection>(url)),
      retention_(trace_retention_bytes) {
  migrate(*owner_);
  const auto deadline = std::chrono::steady_clock::now() + kNodeLockWait;
  for (;;) {
    const PgResult got = owner_->exec("SELECT pg_try_advisory_lock($1::bigint)", {kNodeLock});
    if (got.boolean(0, 0)) break;
    if (std::chrono::steady_clock::now() > deadline) {
      throw StoreError("another smcsim node is serving the database " + redact_db_url(url) +
                       " (one node per database until clusters are supported)");
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  const PgResult sum =
      owner_->exec("SELECT COALESCE(SUM(bytes), 0) FROM traces WHERE NOT evicted");
  retained_bytes_ = sum.int64(0, 0);
  if (retention_) {
    const std::int64_t n = evict_traces_over(*retention_);
    if (n > 0) {
      log_line("trace retention: evicted the traces of the " + std::to_string(n) +
               " oldest jobs at open (" + std::to_string(retained_bytes_.load()) +
               " bytes of traces held)");
    }
  }
}

PgStore::~PgStore() = default;

void PgStore::migrate(PgConnection& c) {
  PgTransaction tx(c);
  // Nodes starting together: the first migrates, the others wait here and then find the
  // schema current.
  c.exec("SELECT pg_advisory_xact_lock($1::bigint)", {kMigrationLock});
  c.script("CREATE TABLE IF NOT EXISTS smcsim_schema (version INTEGER NOT NULL)");
  const PgResult got = c.exec("SELECT version FROM smcsim_schema");
  const int current = got.rows() == 0 ? 0 : static_cast<int>(got.int64(0, 0));
  if (got.rows() == 0) c.script("INSERT INTO smcsim_schema (version) VALUES (0)");
  if (current > kSchemaVersion) {
    throw StoreError("database schema version " + std::to_string(current) +
                     " is newer than this smcsim understands (" + std::to_string(kSchemaVersion) +
                     ")");
  }
  for (int v = current; v < kMigrationCount; ++v) {
    c.script(kMigrations[v]);
    c.exec("UPDATE smcsim_schema SET version = $1::integer", {v + 1});
  }
  tx.commit();
}

JobRecord PgStore::insert(const std::string& id, const std::optional<std::string>& name,
                          const std::string& spec,
                          const std::optional<std::string>& idempotency_key,
                          const std::string& created_at) {
  return retrying([&](PgConnection& c) -> JobRecord {
    // One statement: of two requests racing with one key (on any node) one inserts and the
    // other finds the row, since ON CONFLICT waits for the first to commit. The id conflicts
    // only with itself, on a retry of an insert that committed unheard: the job is there.
    const PgResult r = c.exec(
        std::string("INSERT INTO jobs (id, name, status, spec, idempotency_key, created_at) "
                    "VALUES ($1, $2, 'queued', $3, $4, $5) ON CONFLICT DO NOTHING RETURNING ") +
            kColumns,
        {id, name, spec, idempotency_key, created_at});
    if (r.rows() == 1) return read_record(r, 0);
    const PgResult existing = idempotency_key ? c.exec(kSelectByKey, {*idempotency_key})
                                              : c.exec(kSelectById, {id});
    if (existing.rows() == 0) throw StoreError("job " + id + " could not be inserted");
    return read_record(existing, 0);
  });
}

std::optional<JobRecord> PgStore::find(const std::string& id) {
  return retrying([&](PgConnection& c) -> std::optional<JobRecord> {
    return first_record(c.exec(kSelectById, {id}));
  });
}

std::optional<JobRecord> PgStore::find_by_key(const std::string& idempotency_key) {
  return retrying([&](PgConnection& c) -> std::optional<JobRecord> {
    return first_record(c.exec(kSelectByKey, {idempotency_key}));
  });
}

std::vector<JobRecord> PgStore::list(const std::optional<std::string>& status, int limit,
                                     std::optional<std::int64_t> before_seq) {
  return retrying([&](PgConnection& c) -> std::vector<JobRecord> {
    const PgResult r =
        c.exec(std::string("SELECT ") + kColumns +
                    " FROM jobs WHERE ($1::text IS NULL OR status = $1::text) AND seq < $2::bigint"
                    " ORDER BY seq DESC LIMIT $3::bigint",
                {status, before_seq.value_or(INT64_MAX), static_cast<std::int64_t>(limit)});
    std::vector<JobRecord> out;
    out.reserve(static_cast<std::size_t>(r.rows()));
    for (int i = 0; i < r.rows(); ++i) out.push_back(read_record(r, i));
    return out;
  });
}

bool PgStore::claim(const std::string& id, const std::string& started_at) {
  // Tried again after a claim that may have committed unheard of, it also takes back a job
  // running since its own started_at.
  bool retry = false;
  return retrying([&](PgConnection& c) -> bool {
    const bool again = std::exchange(retry, true);
    return c.exec(again ? "UPDATE jobs SET status = 'running', started_at = $1 WHERE id = $2 AND "
                          "(status = 'queued' OR (status = 'running' AND started_at = $1))"
                        : "UPDATE jobs SET status = 'running', started_at = $1 WHERE id = $2 AND "
                          "status = 'queued'",
                  {started_at, id})
               .affected() == 1;
  });
}

bool PgStore::cancel_queued(const std::string& id, const std::string& finished_at) {
  bool retry = false;  // as claim()
  return retrying([&](PgConnection& c) -> bool {
    const bool again = std::exchange(retry, true);
    return c.exec(again ? "UPDATE jobs SET status = 'canceled', finished_at = $1 WHERE id = $2 "
                          "AND (status = 'queued' OR (status = 'canceled' AND started_at IS NULL "
                          "AND finished_at = $1))"
                        : "UPDATE jobs SET status = 'canceled', finished_at = $1 WHERE id = $2 "
                          "AND status = 'queued'",
                  {finished_at, id})
               .affected() == 1;
  });
}

void PgStore::requeue(const std::string& id) {
  return retrying([&](PgConnection& c) -> void {
    c.exec("UPDATE jobs SET status = 'queued', started_at = NULL "
            "WHERE id = $1 AND status = 'running'",
            {id});
  });
}

void PgStore::finish(const std::string& id, const JobOutcome& outcome) {
  // Idempotent, so a retry after a commit unheard of writes the same again.
  const std::int64_t added = retrying([&](PgConnection& c) -> std::int64_t {
    std::int64_t delta = 0;
    PgTransaction tx(c);
    const PgResult job = c.exec(
        "UPDATE jobs SET status = $1, finished_at = $2, metrics = $3, bounds = $4, error = $5, "
        "samples = $6::bigint, software = $7, software_commit = $8 WHERE id = $9 RETURNING seq",
        {outcome.status, outcome.finished_at, outcome.metrics, outcome.bounds, outcome.error,
         outcome.trace ? outcome.trace->header.samples : std::int64_t{0},
         std::string(software_version()), std::string(software_commit()), id});
    if (job.rows() != 1) throw StoreError("job " + id + " vanished before it could be finished");
    const std::int64_t seq = job.int64(0, 0);
    if (outcome.trace) {
      // A trace stored before for this job (none in practice: a job finishes once) is replaced.
      const PgResult before = c.exec(
          "DELETE FROM traces WHERE job_seq = $1::bigint RETURNING bytes, evicted", {seq});
      if (before.rows() == 1 && !before.boolean(0, 1)) delta -= before.int64(0, 0);
      const EncodedTrace& trace = *outcome.trace;
      const std::string header = trace.header.serialize();
      c.exec("INSERT INTO traces (job_seq, header, complete, bytes) "
              "VALUES ($1::bigint, $2::bytea, $3::boolean, $4::bigint)",
              {seq, PgParam::bytes(header), PgParam::boolean(outcome.trace_complete),
               static_cast<std::int64_t>(trace.bytes())});
      for (std::size_t b = 0; b < trace.blocks.size(); ++b) {
        c.exec("INSERT INTO trace_blocks (job_seq, block, data) "
                "VALUES ($1::bigint, $2::bigint, $3::bytea)",
                {seq, static_cast<std::int64_t>(b), PgParam::bytes(trace.blocks[b])});
      }
      delta += static_cast<std::int64_t>(trace.bytes());
    }
    tx.commit();
    return delta;
  });
  retained_bytes_ += added;
  if (retention_ && retained_bytes_ > *retention_) {
    try {
      evict_traces_over(*retention_);
    } catch (const std::exception& e) {
      // The job is stored; the next finish tries again.
      log_line(std::string("trace retention: eviction failed: ") + e.what());
    }
  }
}

// Reads the total from the database first, since another node may have stored or evicted
// traces meanwhile.
std::int64_t PgStore::evict_traces_over(std::int64_t target_bytes) {
  std::int64_t total = 0;
  for (;;) {
    // One batch a transaction; a retry after a commit unheard of finds those traces evicted.
    const std::int64_t evicted = retrying([&](PgConnection& c) -> std::int64_t {
      PgTransaction tx(c);
      // One evicting transaction at a time across nodes, so two do not both evict for the same
      // excess; the sum is then the database's, not this node's view of it.
      c.exec("SELECT pg_advisory_xact_lock($1::bigint)", {kEvictionLock});
      const std::int64_t held =
          c.exec("SELECT COALESCE(SUM(bytes), 0) FROM traces WHERE NOT evicted").int64(0, 0);
      const PgResult oldest =
          c.exec("SELECT job_seq, bytes FROM traces WHERE NOT evicted ORDER BY job_seq "
                 "LIMIT $1::bigint",
                 {kEvictBatch});
      std::int64_t freed = 0;
      std::int64_t n = 0;
      for (int i = 0; i < oldest.rows() && held - freed > target_bytes; ++i) {
        const std::int64_t seq = oldest.int64(i, 0);
        c.exec("DELETE FROM trace_blocks WHERE job_seq = $1::bigint", {seq});
        c.exec("UPDATE traces SET evicted = true WHERE job_seq = $1::bigint", {seq});
        freed += oldest.int64(i, 1);
        ++n;
      }
      tx.commit();
      retained_bytes_ = held - freed;
      return n;
    });
    evicted_count_ += evicted;
    total += evicted;
    if (evicted == 0) break;
  }
  return total;
}

bool PgStore::remove(const std::string& id) {
  return retrying([&](PgConnection& c) -> bool {
    PgTransaction tx(c);
    const PgResult trace = c.exec(
        "SELECT t.bytes FROM traces t JOIN jobs j ON j.seq = t.job_seq "
        "WHERE j.id = $1 AND NOT t.evicted",
        {id});
    const std::int64_t held = trace.rows() == 1 ? trace.int64(0, 0) : 0;
    const bool removed =
        c.exec("DELETE FROM jobs WHERE id = $1 AND status IN ('succeeded', 'failed', 'canceled')",
                {id})
            .affected() == 1;
    tx.commit();
    if (removed) retained_bytes_ -= held;
    return removed;
  });
}

std::vector<std::string> PgStore::recover() {
  return retrying([&](PgConnection& c) -> std::vector<std::string> {
    PgTransaction tx(c);
    c.script("UPDATE jobs SET status = 'queued', started_at = NULL WHERE status = 'running'");
    const PgResult r = c.exec("SELECT id FROM jobs WHERE status = 'queued' ORDER BY seq");
    tx.commit();
    std::vector<std::string> ids;
    ids.reserve(static_cast<std::size_t>(r.rows()));
    for (int i = 0; i < r.rows(); ++i) ids.push_back(r.text(i, 0));
    return ids;
  });
}

std::map<std::string, std::int64_t> PgStore::status_counts(const PgResult& r) {
  std::map<std::string, std::int64_t> counts = zero_status_counts();
  for (int i = 0; i < r.rows(); ++i) counts[r.text(i, 0)] = r.int64(i, 1);
  return counts;
}

std::map<std::string, std::int64_t> PgStore::count_by_status() {
  return retrying([&](PgConnection& c) -> std::map<std::string, std::int64_t> {
    return status_counts(c.exec("SELECT status, COUNT(*) FROM jobs GROUP BY status"));
  });
}

std::optional<TraceInfo> PgStore::trace_info(const std::string& id) {
  return retrying([&](PgConnection& c) -> std::optional<TraceInfo> {
    const PgResult r = c.exec(
        "SELECT t.job_seq, t.header, t.complete, t.bytes, t.evicted FROM traces t "
        "JOIN jobs j ON j.seq = t.job_seq WHERE j.id = $1",
        {id});
    if (r.rows() == 0) return std::nullopt;
    TraceInfo info;
    info.job_seq = r.int64(0, 0);
    info.header = TraceHeader::parse(r.bytea(0, 1));
    info.complete = r.boolean(0, 2);
    info.bytes = r.int64(0, 3);
    info.evicted = r.boolean(0, 4);
    return info;
  });
}

std::optional<std::string> PgStore::trace_block(std::int64_t job_seq, std::int64_t block) {
  return retrying([&](PgConnection& c) -> std::optional<std::string> {
    // Binary: the frame's bytes as stored, not twice as many in hex.
    const PgResult r = c.exec(
        "SELECT data FROM trace_blocks WHERE job_seq = $1::bigint AND block = $2::bigint",
        {job_seq, block}, true);
    if (r.rows() == 0) return std::nullopt;
    return std::string(r.raw(0, 0));
  });
}

bool PgStore::healthy() {
  // Not retried: /readyz says at once that the database does not answer.
  try {
    PgPool::Lease c = pool_.acquire();
    return c->exec("SELECT 1").int64(0, 0) == 1;
  } catch (const StoreError&) {
    return false;
  }
}

}  // namespace smcsim::server
