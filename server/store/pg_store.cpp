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
    // Version 3: the queue's claims are leases (Store): a job's and a point's attempt (the
    // claim token a result must carry) and lease deadline; a job's loop shape (claim_jobs()
    // pairs two of one shape), its claim's random token (a retried claim finds its job) and a
    // cancel asked of the node that runs it. Triggers NOTIFY smcsim_work when work is queued,
    // a sweep is added or canceled, or a cancel is asked, so idle nodes wake at once; an
    // insert notifies once a statement (a sweep's points come in one).
    R"sql(
ALTER TABLE jobs ADD COLUMN shape TEXT;
ALTER TABLE jobs ADD COLUMN attempt BIGINT NOT NULL DEFAULT 0;
ALTER TABLE jobs ADD COLUMN lease_until TIMESTAMPTZ;
ALTER TABLE jobs ADD COLUMN cancel_requested BOOLEAN NOT NULL DEFAULT false;
ALTER TABLE jobs ADD COLUMN claim TEXT;
CREATE INDEX jobs_by_claim ON jobs (claim) WHERE status = 'running';
CREATE INDEX jobs_leased ON jobs (lease_until) WHERE status = 'running';
ALTER TABLE sweep_points ADD COLUMN attempt BIGINT NOT NULL DEFAULT 0;
ALTER TABLE sweep_points ADD COLUMN lease_until TIMESTAMPTZ;
CREATE INDEX sweep_points_leased ON sweep_points (lease_until) WHERE status = 'running';
CREATE FUNCTION smcsim_notify_work() RETURNS trigger LANGUAGE plpgsql AS $$
BEGIN
  PERFORM pg_notify('smcsim_work', '');
  RETURN NULL;
END
$$;
CREATE TRIGGER jobs_added AFTER INSERT ON jobs
  FOR EACH STATEMENT EXECUTE FUNCTION smcsim_notify_work();
CREATE TRIGGER jobs_requeued AFTER UPDATE OF status ON jobs
  FOR EACH ROW WHEN (NEW.status = 'queued') EXECUTE FUNCTION smcsim_notify_work();
CREATE TRIGGER jobs_cancel_requested AFTER UPDATE OF cancel_requested ON jobs
  FOR EACH ROW WHEN (NEW.cancel_requested) EXECUTE FUNCTION smcsim_notify_work();
CREATE TRIGGER points_added AFTER INSERT ON sweep_points
  FOR EACH STATEMENT EXECUTE FUNCTION smcsim_notify_work();
CREATE TRIGGER points_requeued AFTER UPDATE OF status ON sweep_points
  FOR EACH ROW WHEN (NEW.status = 'queued') EXECUTE FUNCTION smcsim_notify_work();
CREATE TRIGGER sweeps_added AFTER INSERT ON sweeps
  FOR EACH STATEMENT EXECUTE FUNCTION smcsim_notify_work();
CREATE TRIGGER sweeps_canceled AFTER UPDATE OF status ON sweeps
  FOR EACH ROW WHEN (NEW.status = 'canceled') EXECUTE FUNCTION smcsim_notify_work();
)sql",
    // Version 4: NOTIFY smcsim_change with the id of a job or sweep whose status changed, so
    // that a ?wait= or an event stream on any node answers when the node that ran it stored it
    // (it re-read only once a second before).
    R"sql(
CREATE FUNCTION smcsim_notify_change() RETURNS trigger LANGUAGE plpgsql AS $$
BEGIN
  PERFORM pg_notify('smcsim_change', NEW.id);
  RETURN NULL;
END
$$;
CREATE TRIGGER jobs_changed AFTER UPDATE OF status ON jobs
  FOR EACH ROW WHEN (NEW.status IS DISTINCT FROM OLD.status)
  EXECUTE FUNCTION smcsim_notify_change();
CREATE TRIGGER sweeps_changed AFTER UPDATE OF status ON sweeps
  FOR EACH ROW WHEN (NEW.status IS DISTINCT FROM OLD.status)
  EXECUTE FUNCTION smcsim_notify_change();
)sql",
    // Version 5: a running job's progress as its node publishes it, so that a GET or an event
    // stream on another node shows it (it showed 0 until the job ended).
    R"sql(
ALTER TABLE jobs ADD COLUMN progress DOUBLE PRECISION;
)sql",
    // Version 6: a job's admission (insert()) as one call: under the advisory lock p_lock, the
    // job with this id or key if there is one, else nothing when p_limit jobs are queued, else
    // the new job. In one statement the lock is held for the server's work alone, not for
    // round trips to the node: the same check as three statements in a transaction halved
    // the POSTs two nodes took a second.
    R"sql(
CREATE FUNCTION smcsim_admit_job(p_lock BIGINT, p_id TEXT, p_name TEXT, p_spec TEXT,
                                 p_key TEXT, p_created_at TEXT, p_shape TEXT, p_limit BIGINT)
  RETURNS SETOF jobs LANGUAGE plpgsql AS $$
BEGIN
  PERFORM pg_advisory_xact_lock(p_lock);
  RETURN QUERY SELECT * FROM jobs WHERE id = p_id OR idempotency_key = p_key LIMIT 1;
  IF FOUND THEN
    RETURN;
  END IF;
  IF (SELECT COUNT(*) FROM jobs WHERE status = 'queued') >= p_limit THEN
    RETURN;
  END IF;
  RETURN QUERY INSERT INTO jobs (id, name, status, spec, idempotency_key, created_at, shape)
    VALUES (p_id, p_name, 'queued', p_spec, p_key, p_created_at, p_shape) RETURNING *;
END
$$;
)sql",
};
constexpr int kMigrationCount = static_cast<int>(std::size(kMigrations));
// The channels the triggers above NOTIFY (their SQL names them as written when they were
// added) and the listener LISTENs on.
constexpr const char* kWorkChannel = "smcsim_work";
constexpr const char* kChangeChannel = "smcsim_change";
static_assert(kMigrationCount == PgStore::kSchemaVersion);

// Advisory lock keys (any 64-bit numbers, "smcsim" in ASCII and a counter, one per use), each
// held for its transaction: the migration's, an eviction's and a job's admission
// (smcsim_admit_job). 0x...0005 is a sweep's admission, a session lock (pg_sweep_store.cpp);
// 0x...0002 was the single serving node's session lock before the queue's leases.
constexpr std::int64_t kMigrationLock = 0x736d6373696d0001;
constexpr std::int64_t kEvictionLock = 0x736d6373696d0003;
constexpr std::int64_t kAdmissionLock = 0x736d6373696d0004;
// A lease deadline from the database's clock: $n milliseconds from now.
constexpr const char* kLeaseFromNow = "now() + $LEASE::bigint * interval '1 millisecond'";
constexpr std::int64_t kEvictBatch = 64;

constexpr const char* kColumns =
    "seq, id, name, status, spec, idempotency_key, created_at, started_at, finished_at, "
    "metrics, bounds, error, samples, software, software_commit, progress";
const std::string kSelectById = std::string("SELECT ") + kColumns + " FROM jobs WHERE id = $1";
constexpr const char* kCountQueued = "SELECT COUNT(*) FROM jobs WHERE status = 'queued'";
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
  j.progress = r.optional_real(row, 15);
  return j;
}

std::optional<JobRecord> first_record(const PgResult& r) {
  if (r.rows() == 0) return std::nullopt;
  return read_record(r, 0);
}

// kLeaseFromNow with the lease's parameter number.
std::string lease_from_now(int parameter) {
  std::string sql = kLeaseFromNow;
  sql.replace(sql.find("LEASE"), 5, std::to_string(parameter));
  return sql;
}

}  // namespace

PgStore::PgStore(const std::string& url, std::optional<std::int64_t> trace_retention_bytes,
                 std::chrono::milliseconds lease)
    : url_(url), pool_(url, kMaxConnections), retention_(trace_retention_bytes), lease_(lease) {
  {
    PgPool::Lease c = pool_.acquire();
    migrate(*c);
    retained_bytes_ =
        c->exec("SELECT COALESCE(SUM(bytes), 0) FROM traces WHERE NOT evicted").int64(0, 0);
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

PgStore::~PgStore() {
  stopping_ = true;
  if (listener_.joinable()) listener_.join();
}

void PgStore::subscribe(std::function<void()> on_work,
                        std::function<void(const std::string& id)> on_change) {
  {
    // Under the mutex the listener calls them under: once this returns, the previous
    // callbacks are not running and will not run again.
    std::lock_guard lock(listen_mutex_);
    on_work_ = std::move(on_work);
    on_change_ = std::move(on_change);
  }
  if (!listener_.joinable()) listener_ = std::thread([this] { listen(); });
}

void PgStore::notify_subscriber(const std::vector<PgConnection::Notification>& got) {
  std::lock_guard lock(listen_mutex_);
  bool work = false;
  for (const PgConnection::Notification& n : got) {
    if (n.channel == kChangeChannel) {
      if (on_change_) on_change_(n.payload);
    } else {
      work = true;  // one call for any number of them
    }
  }
  if (work && on_work_) on_work_();
}

void PgStore::listen() {
  // Short waits, so that the destructor is not held up; a broken connection is made again
  // with backoff, and every (re)connection counts as a notification, since the ones sent
  // while it was down are not replayed.
  auto backoff = std::chrono::milliseconds(100);
  while (!stopping_) {
    try {
      PgConnection c(url_);
      c.script(std::string("LISTEN ") + kWorkChannel + "; LISTEN " + kChangeChannel);
      backoff = std::chrono::milliseconds(100);
      notify_subscriber({{kWorkChannel, ""}});
      while (!stopping_) {
        const std::vector<PgConnection::Notification> got =
            c.wait_for_notifications(std::chrono::milliseconds(200));
        if (!got.empty()) notify_subscriber(got);
      }
    } catch (const StoreError&) {
      const auto until = std::chrono::steady_clock::now() + backoff;
      while (!stopping_ && std::chrono::steady_clock::now() < until) {
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
      }
      backoff = std::min(2 * backoff, std::chrono::milliseconds(2'000));
    }
  }
}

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

std::optional<JobRecord> PgStore::insert(const std::string& id,
                                         const std::optional<std::string>& name,
                                         const std::string& spec,
                                         const std::optional<std::string>& idempotency_key,
                                         const std::string& created_at,
                                         const std::optional<std::string>& shape,
                                         std::int64_t queue_limit) {
  return retrying([&](PgConnection& c) -> std::optional<JobRecord> {
    // One admission at a time across the cluster (smcsim_admit_job, schema version 6), so that
    // the count and the insert are one step: under READ COMMITTED alone, POSTs on two nodes
    // would each count the queue without the other's job and pass the limit together. It also
    // settles two requests racing with one key, and a retry of an insert that committed
    // unheard of finds its job by the id.
    const PgResult r = c.exec(std::string("SELECT ") + kColumns +
                                  " FROM smcsim_admit_job($1::bigint, $2, $3, $4, $5, $6, $7, "
                                  "$8::bigint)",
                              {kAdmissionLock, id, name, spec, idempotency_key, created_at, shape,
                               queue_limit});
    if (r.rows() == 0) return std::nullopt;
    return read_record(r, 0);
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

std::vector<JobClaim> PgStore::claim_jobs(const std::string& started_at, int limit) {
  // The claim carries a random token too, so that a retry after a claim that committed unheard
  // of takes back those jobs rather than leaving them running with no worker.
  const std::string token = claim_token();
  bool retry = false;
  return retrying([&](PgConnection& c) -> std::vector<JobClaim> {
    PgResult r = [&] {
      if (std::exchange(retry, true)) {
        PgResult mine = c.exec(
            "SELECT seq, id, attempt FROM jobs WHERE claim = $1 AND status = 'running'", {token});
        if (mine.rows() > 0) return mine;
      }
      // One statement; SKIP LOCKED: nodes claiming at once each take other jobs rather than
      // waiting for the first's rows and then finding them taken. The second job is taken
      // only when it has the first's shape (the two share one step loop).
      return c.exec(
          "WITH head AS (SELECT seq, shape FROM jobs WHERE status = 'queued' ORDER BY seq "
          "LIMIT $3::bigint FOR UPDATE SKIP LOCKED), "
          "pick AS (SELECT seq FROM head WHERE seq = (SELECT MIN(seq) FROM head) OR "
          "(shape IS NOT NULL AND shape = (SELECT shape FROM head ORDER BY seq LIMIT 1))) "
          "UPDATE jobs j SET status = 'running', started_at = $1, attempt = j.attempt + 1, "
          "lease_until = " + lease_from_now(2) + ", cancel_requested = false, claim = $4, "
          "progress = NULL "
          "FROM pick WHERE j.seq = pick.seq RETURNING j.seq, j.id, j.attempt",
          {started_at, static_cast<std::int64_t>(lease_.count()),
           static_cast<std::int64_t>(limit), token});
    }();
    std::vector<std::pair<std::int64_t, JobClaim>> claimed;
    for (int i = 0; i < r.rows(); ++i) {
      claimed.push_back({r.int64(i, 0), {r.text(i, 1), r.int64(i, 2)}});
    }
    std::sort(claimed.begin(), claimed.end(),
              [](const auto& x, const auto& y) { return x.first < y.first; });
    std::vector<JobClaim> jobs;
    for (auto& [seq, claim] : claimed) jobs.push_back(std::move(claim));
    return jobs;
  });
}

bool PgStore::cancel_queued(const std::string& id, const std::string& finished_at) {
  // Tried again after a cancel that may have committed unheard of, it finds its own.
  bool retry = false;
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

bool PgStore::request_cancel(const std::string& id) {
  return retrying([&](PgConnection& c) -> bool {
    return c.exec("UPDATE jobs SET cancel_requested = true WHERE id = $1 AND status = 'running'",
                  {id})
               .affected() == 1;
  });
}

void PgStore::requeue(const std::string& id, std::int64_t attempt) {
  return retrying([&](PgConnection& c) -> void {
    c.exec("UPDATE jobs SET status = 'queued', started_at = NULL, lease_until = NULL "
           "WHERE id = $1 AND status = 'running' AND attempt = $2::bigint",
           {id, attempt});
  });
}

HeldWork PgStore::renew_leases(const HeldWork& held) {
  if (held.empty()) return {};
  return retrying([&](PgConnection& c) -> HeldWork {
    HeldWork lost;
    const auto lease = static_cast<std::int64_t>(lease_.count());
    PgTransaction tx(c);
    for (const JobClaim& j : held.jobs) {
      if (c.exec("UPDATE jobs SET lease_until = " + lease_from_now(1) +
                     " WHERE id = $2 AND status = 'running' AND attempt = $3::bigint",
                 {lease, j.id, j.attempt})
              .affected() != 1) {
        lost.jobs.push_back(j);
      }
    }
    for (const PointClaim& p : held.points) {
      if (c.exec("UPDATE sweep_points SET lease_until = " + lease_from_now(1) +
                     " WHERE sweep_seq = (SELECT seq FROM sweeps WHERE id = $2) AND "
                     "n = $3::bigint AND status = 'running' AND attempt = $4::bigint",
                 {lease, p.sweep_id, p.n, p.attempt})
              .affected() != 1) {
        lost.points.push_back(p);
      }
    }
    tx.commit();
    return lost;
  });
}

void PgStore::publish_progress(const std::vector<JobProgress>& running) {
  if (running.empty()) return;
  retrying([&](PgConnection& c) {
    for (const JobProgress& j : running) {
      c.exec("UPDATE jobs SET progress = $1::float8 WHERE id = $2 AND status = 'running' AND "
             "attempt = $3::bigint",
             {j.progress, j.claim.id, j.claim.attempt});
    }
  });
}

HeldWork PgStore::stop_requests(const HeldWork& held) {
  if (held.empty()) return {};
  return retrying([&](PgConnection& c) -> HeldWork {
    HeldWork stop;
    for (const JobClaim& j : held.jobs) {
      if (c.exec("SELECT 1 FROM jobs WHERE id = $1 AND status = 'running' AND "
                 "attempt = $2::bigint AND NOT cancel_requested",
                 {j.id, j.attempt})
              .rows() == 0) {
        stop.jobs.push_back(j);
      }
    }
    for (const PointClaim& p : held.points) {
      if (c.exec("SELECT 1 FROM sweep_points p JOIN sweeps w ON w.seq = p.sweep_seq "
                 "WHERE w.id = $1 AND p.n = $2::bigint AND p.status = 'running' AND "
                 "p.attempt = $3::bigint AND w.status IN ('queued', 'running')",
                 {p.sweep_id, p.n, p.attempt})
              .rows() == 0) {
        stop.points.push_back(p);
      }
    }
    return stop;
  });
}

std::int64_t PgStore::reap_expired() {
  // Also work running with no lease at all: left by a node of schema 2, before leases.
  return retrying([&](PgConnection& c) -> std::int64_t {
    PgTransaction tx(c);
    std::int64_t reaped =
        c.exec("UPDATE jobs SET status = 'queued', started_at = NULL, lease_until = NULL "
               "WHERE status = 'running' AND (lease_until IS NULL OR lease_until < now())")
            .affected();
    reaped += c.exec("UPDATE sweep_points SET status = 'queued', lease_until = NULL "
                     "WHERE status = 'running' AND (lease_until IS NULL OR lease_until < now()) "
                     "AND sweep_seq IN (SELECT seq FROM sweeps WHERE status IN "
                     "('queued', 'running'))")
                  .affected();
    tx.commit();
    return reaped;
  });
}

std::int64_t PgStore::count_queued() {
  return retrying([&](PgConnection& c) -> std::int64_t {
    return c.exec(kCountQueued).int64(0, 0);
  });
}

bool PgStore::finish(const std::string& id, const JobOutcome& outcome) {
  // Written only under the job's current claim (fencing). A retry after a commit unheard of
  // finds the job finished as this outcome says, under this claim: stored.
  bool retry = false;
  bool stored = false;
  const std::int64_t added = retrying([&](PgConnection& c) -> std::int64_t {
    std::int64_t delta = 0;
    const bool again = std::exchange(retry, true);
    PgTransaction tx(c);
    const PgResult job = c.exec(
        "UPDATE jobs SET status = $1, finished_at = $2, metrics = $3, bounds = $4, error = $5, "
        "samples = $6::bigint, software = $7, software_commit = $8, lease_until = NULL "
        "WHERE id = $9 AND status = 'running' AND attempt = $10::bigint RETURNING seq",
        {outcome.status, outcome.finished_at, outcome.metrics, outcome.bounds, outcome.error,
         outcome.trace ? outcome.trace->header.samples : std::int64_t{0},
         std::string(software_version()), std::string(software_commit()), id, outcome.attempt});
    if (job.rows() != 1) {
      stored = again && c.exec("SELECT 1 FROM jobs WHERE id = $1 AND status = $2 AND "
                               "finished_at = $3 AND attempt = $4::bigint",
                               {id, outcome.status, outcome.finished_at, outcome.attempt})
                                .rows() == 1;
      return 0;
    }
    stored = true;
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
  return stored;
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
  bool retry = false;
  std::int64_t held = 0;  // the trace's bytes, as the first attempt that read them found
  return retrying([&](PgConnection& c) -> bool {
    const bool again = std::exchange(retry, true);
    PgTransaction tx(c);
    const PgResult trace = c.exec(
        "SELECT t.bytes FROM traces t JOIN jobs j ON j.seq = t.job_seq "
        "WHERE j.id = $1 AND NOT t.evicted",
        {id});
    if (trace.rows() == 1) held = trace.int64(0, 0);
    bool removed =
        c.exec("DELETE FROM jobs WHERE id = $1 AND status IN ('succeeded', 'failed', 'canceled')",
                {id})
            .affected() == 1;
    // A retry may follow a delete that committed unheard of: the job is gone then, by this
    // call or by a concurrent DELETE, which is the same answer. (It answered 404 before.)
    if (!removed && again) removed = c.exec(kSelectById, {id}).rows() == 0;
    tx.commit();
    if (removed) retained_bytes_ -= held;
    return removed;
  });
}

std::int64_t PgStore::recover() {
  // Other nodes may be running jobs: only work whose lease expired is taken back (the leases of
  // a previous process of this node expire within lease() of its death).
  return reap_expired();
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
