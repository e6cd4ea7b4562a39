// The sweep half of PgStore: the sweeps and sweep_points tables.
#include "store/pg_store.hpp"

#include <algorithm>
#include <cstdio>
#include <random>
#include <utility>

namespace smcsim::server {
namespace {

constexpr const char* kSweepColumns =
    "seq, id, name, mode, status, spec, total, created_at, started_at, finished_at, result, error, "
    "idempotency_key";

SweepRecord read_sweep(const PgResult& r, int row) {
  SweepRecord s;
  s.seq = r.int64(row, 0);
  s.id = r.text(row, 1);
  s.name = r.optional_text(row, 2);
  s.mode = r.text(row, 3);
  s.status = r.text(row, 4);
  s.spec = r.text(row, 5);
  s.total = r.int64(row, 6);
  s.created_at = r.text(row, 7);
  s.started_at = r.optional_text(row, 8);
  s.finished_at = r.optional_text(row, 9);
  s.result = r.optional_text(row, 10);
  s.error = r.optional_text(row, 11);
  s.idempotency_key = r.optional_text(row, 12);
  return s;
}

constexpr const char* kPointColumns = "n, vals, status, metrics, error, samples, attempt";

// admit_sweep()'s advisory lock, a session's (pg_store.cpp has 0001 to 0004), and how long a
// POST tries for it.
constexpr std::int64_t kSweepAdmissionLock = 0x736d6373696d0005;
constexpr std::chrono::seconds kSweepAdmissionWait{5};

PointRecord read_point(const PgResult& r, int row) {
  PointRecord p;
  p.n = r.int64(row, 0);
  p.values = r.text(row, 1);
  p.status = r.text(row, 2);
  p.metrics = r.optional_text(row, 3);
  p.error = r.optional_text(row, 4);
  p.samples = r.optional_text(row, 5);
  p.attempt = r.int64(row, 6);
  return p;
}

const std::string kSelectSweepByKey =
    std::string("SELECT ") + kSweepColumns + " FROM sweeps WHERE idempotency_key = $1";

// Queued points n = first, first + 1, ... of the sweep `seq`, one statement: the values go as
// one text array, unnested with their ordinal.
void insert_points(PgConnection& c, std::int64_t seq, std::int64_t first,
                   const std::vector<std::string>& values) {
  if (values.empty()) return;
  std::string array = "{";
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (i > 0) array += ',';
    array += '"';
    for (const char ch : values[i]) {
      if (ch == '"' || ch == '\\') array += '\\';
      array += ch;
    }
    array += '"';
  }
  array += '}';
  // ON CONFLICT: a retry of a batch that committed unheard of adds nothing.
  c.exec("INSERT INTO sweep_points (sweep_seq, n, vals, status) "
         "SELECT $1::bigint, $2::bigint + v.i - 1, v.vals, 'queued' "
         "FROM unnest($3::text[]) WITH ORDINALITY AS v(vals, i) ON CONFLICT DO NOTHING",
         {seq, first, array});
}


}  // namespace

SweepRecord PgStore::insert_sweep(const SweepRecord& sweep,
                                  const std::vector<std::string>& values) {
  return retrying([&](PgConnection& c) -> SweepRecord {
    PgTransaction tx(c);
    const PgResult r = c.exec(
        std::string("INSERT INTO sweeps (id, name, mode, status, spec, total, created_at, "
                    "idempotency_key) VALUES ($1, $2, $3, 'queued', $4, $5::bigint, $6, $7) "
                    "ON CONFLICT DO NOTHING RETURNING ") +
            kSweepColumns,
        {sweep.id, sweep.name, sweep.mode, sweep.spec, sweep.total, sweep.created_at,
         sweep.idempotency_key});
    if (r.rows() == 0) {
      // The key is taken (perhaps by a request on another node that just committed), or this
      // is a retry of an insert that committed unheard of: the sweep and its points are there.
      const PgResult existing =
          sweep.idempotency_key
              ? c.exec(kSelectSweepByKey, {sweep.idempotency_key})
              : c.exec(std::string("SELECT ") + kSweepColumns + " FROM sweeps WHERE id = $1",
                       {sweep.id});
      if (existing.rows() == 0) throw StoreError("sweep " + sweep.id + " could not be inserted");
      return read_sweep(existing, 0);
    }
    SweepRecord record = read_sweep(r, 0);
    insert_points(c, record.seq, 0, values);
    tx.commit();
    return record;
  });
}

bool PgStore::admit_sweep(const std::function<void()>& admit) {
  std::lock_guard node(admission_mutex_);
  // A session lock on a connection of its own, held while `admit` reads the bounds and
  // inserts through others: the check spans several statements and the runner's
  // reservations, more than one transaction's lock could cover. A node that dies holding it
  // lets go with its session.
  PgPool::Lease held = pool_.acquire();
  // Tried, not waited for: a holder that stalled (SIGSTOP, a partition) must not hold every
  // other node's sweep POSTs, nor their HTTP threads, for as long as it stalls.
  const auto deadline = std::chrono::steady_clock::now() + kSweepAdmissionWait;
  while (held->exec("SELECT pg_try_advisory_lock($1::bigint)::int", {kSweepAdmissionLock})
             .int64(0, 0) != 1) {
    if (std::chrono::steady_clock::now() > deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  struct Unlock {
    PgPool::Lease& held;
    ~Unlock() {
      try {
        if (held->exec("SELECT pg_advisory_unlock($1::bigint)::int", {kSweepAdmissionLock})
                .int64(0, 0) == 1) {
          held->script("SET idle_session_timeout = 0");
          return;
        }
      } catch (const StoreError&) {
        // Below: whatever failed, the session may still hold the lock.
      }
      held.discard();  // closed, so its session lets go of the lock
    }
  } unlock{held};
  // And the holder's own stall: the database ends a session idle this long, lock and all. It
  // is idle while `admit` works on other connections, milliseconds normally.
  held->script("SET idle_session_timeout = '10s'");
  admit();
  return true;
}

std::optional<SweepRecord> PgStore::find_sweep(const std::string& id) {
  return retrying([&](PgConnection& c) -> std::optional<SweepRecord> {
    const PgResult r =
        c.exec(std::string("SELECT ") + kSweepColumns + " FROM sweeps WHERE id = $1", {id});
    if (r.rows() == 0) return std::nullopt;
    return read_sweep(r, 0);
  });
}

std::optional<SweepRecord> PgStore::find_sweep_by_key(const std::string& idempotency_key) {
  return retrying([&](PgConnection& c) -> std::optional<SweepRecord> {
    const PgResult r = c.exec(kSelectSweepByKey, {idempotency_key});
    if (r.rows() == 0) return std::nullopt;
    return read_sweep(r, 0);
  });
}

std::vector<SweepRecord> PgStore::list_sweeps(int limit, std::optional<std::int64_t> before_seq) {
  return retrying([&](PgConnection& c) -> std::vector<SweepRecord> {
    const PgResult r = c.exec(std::string("SELECT ") + kSweepColumns +
                                   " FROM sweeps WHERE seq < $1::bigint ORDER BY seq DESC "
                                   "LIMIT $2::bigint",
                               {before_seq.value_or(INT64_MAX), static_cast<std::int64_t>(limit)});
    std::vector<SweepRecord> out;
    for (int i = 0; i < r.rows(); ++i) out.push_back(read_sweep(r, i));
    return out;
  });
}

std::vector<PointRecord> PgStore::claim_points(const std::string& sweep_id,
                                               const std::optional<std::string>& started_at,
                                               int limit) {
  // The claim carries a token of its own, so that a retry after a claim that committed unheard
  // of takes back those points rather than leaving them running with no worker.
  const std::string token = claim_token();
  bool retry = false;
  return retrying([&](PgConnection& c) -> std::vector<PointRecord> {
    return claim_points_on(c, sweep_id, started_at, limit, token, std::exchange(retry, true));
  });
}

std::vector<PointRecord> PgStore::claim_points_on(PgConnection& c, const std::string& sweep_id,
                                                  const std::optional<std::string>& started_at,
                                                  int limit, const std::string& token,
                                                  bool again) {
  std::vector<PointRecord> points;
  const auto read_all = [&points](const PgResult& r) {
    for (int i = 0; i < r.rows(); ++i) points.push_back(read_point(r, i));
  };
  if (again) {
    read_all(c.exec(std::string("SELECT ") + kPointColumns +
                        " FROM sweep_points WHERE claim = $1 AND status = 'running'",
                    {token}));
  }
  if (points.empty()) {
    // One statement; SKIP LOCKED: two workers claiming at once each take other points
    // rather than the second waiting for the first's rows and then finding them taken.
    read_all(c.exec(
        std::string("UPDATE sweep_points SET status = 'running', claim = $2, "
                    "attempt = attempt + 1, "
                    "lease_until = now() + $4::bigint * interval '1 millisecond' "
                    "WHERE (sweep_seq, n) IN (SELECT p.sweep_seq, p.n FROM sweep_points p "
                    "JOIN sweeps w ON w.seq = p.sweep_seq WHERE w.id = $1 "
                    "AND w.status IN ('queued', 'running') AND p.status = 'queued' "
                    "ORDER BY p.n LIMIT $3::bigint FOR UPDATE OF p SKIP LOCKED) RETURNING ") +
            kPointColumns,
        {sweep_id, token, static_cast<std::int64_t>(limit),
         static_cast<std::int64_t>(lease_.count())}));
    if (points.empty()) return points;
  }
  std::sort(points.begin(), points.end(),
            [](const PointRecord& a, const PointRecord& b) { return a.n < b.n; });
  if (started_at) {
    c.exec("UPDATE sweeps SET status = 'running', started_at = $1 "
           "WHERE id = $2 AND status = 'queued'",
           {*started_at, sweep_id});
  }
  return points;
}

std::vector<std::string> PgStore::active_sweeps() {
  return retrying([&](PgConnection& c) -> std::vector<std::string> {
    const PgResult r =
        c.exec("SELECT id FROM sweeps WHERE status IN ('queued', 'running') ORDER BY seq");
    std::vector<std::string> ids;
    for (int i = 0; i < r.rows(); ++i) ids.push_back(r.text(i, 0));
    return ids;
  });
}

std::int64_t PgStore::plan_points(const std::string& sweep_id, std::int64_t from,
                                  const PlanPoints& plan) {
  // A retry after a commit unheard of calls `plan` again; it then finds the points it planned
  // (not finished yet) and plans none.
  return retrying([&](PgConnection& c) -> std::int64_t {
    PgTransaction tx(c);
    // The row lock: one planner of this sweep at a time, across every node.
    const PgResult active = c.exec(
        "SELECT seq FROM sweeps WHERE id = $1 AND status IN ('queued', 'running') FOR UPDATE",
        {sweep_id});
    if (active.rows() == 0) return 0;
    const std::int64_t seq = active.int64(0, 0);
    const PgResult r = c.exec(std::string("SELECT ") + kPointColumns +
                                  " FROM sweep_points WHERE sweep_seq = $1::bigint AND "
                                  "n >= $2::bigint ORDER BY n",
                              {seq, from});
    std::vector<PointRecord> stored;
    stored.reserve(static_cast<std::size_t>(r.rows()));
    for (int i = 0; i < r.rows(); ++i) stored.push_back(read_point(r, i));
    const std::int64_t next =
        c.exec("SELECT COUNT(*) FROM sweep_points WHERE sweep_seq = $1::bigint", {seq})
            .int64(0, 0);
    const std::vector<std::string> values = plan(stored);
    if (values.empty()) return 0;
    insert_points(c, seq, next, values);
    tx.commit();
    return static_cast<std::int64_t>(values.size());
  });
}

std::size_t PgStore::finish_points(const std::string& sweep_id,
                                   const std::vector<PointResult>& results) {
  // A retry after a commit unheard of finds its points finished as it says under their
  // claims: stored.
  bool retry = false;
  return retrying([&](PgConnection& c) -> std::size_t {
    const bool again = std::exchange(retry, true);
    std::optional<PgTransaction> tx;
    if (results.size() > 1) tx.emplace(c);
    const std::size_t stored = finish_points_on(c, sweep_id, results, again);
    if (tx) tx->commit();
    return stored;
  });
}

Store::FinishedAndClaimed PgStore::finish_and_claim_points(const std::string& sweep_id,
                                                           const std::vector<PointResult>& results,
                                                           int limit) {
  const std::string token = claim_token();
  bool retry = false;
  return retrying([&](PgConnection& c) -> FinishedAndClaimed {
    const bool again = std::exchange(retry, true);
    PgTransaction tx(c);
    FinishedAndClaimed out;
    out.stored = finish_points_on(c, sweep_id, results, again);
    out.claimed = claim_points_on(c, sweep_id, std::nullopt, limit, token, again);
    tx.commit();
    return out;
  });
}

std::size_t PgStore::finish_points_on(PgConnection& c, const std::string& sweep_id,
                                      const std::vector<PointResult>& results, bool again) {
  // Each point only while it runs under its claim (fencing).
  std::size_t stored = 0;
  for (const PointResult& r : results) {
    if (c.exec("UPDATE sweep_points SET status = $1, metrics = $2, error = $3, samples = $4, "
               "lease_until = NULL WHERE sweep_seq = (SELECT seq FROM sweeps WHERE id = $5) "
               "AND n = $6::bigint AND status = 'running' AND attempt = $7::bigint",
               {r.status, r.metrics, r.error, r.samples, sweep_id, r.n, r.attempt})
            .affected() == 1) {
      ++stored;
    } else if (again &&
               c.exec("SELECT 1 FROM sweep_points WHERE sweep_seq = (SELECT seq FROM sweeps "
                      "WHERE id = $1) AND n = $2::bigint AND status = $3 AND "
                      "attempt = $4::bigint",
                      {sweep_id, r.n, r.status, r.attempt})
                       .rows() == 1) {
      ++stored;
    }
  }
  return stored;
}

void PgStore::requeue_point(const std::string& sweep_id, std::int64_t n, std::int64_t attempt) {
  return retrying([&](PgConnection& c) -> void {
    c.exec("UPDATE sweep_points SET status = 'queued', lease_until = NULL "
           "WHERE sweep_seq = (SELECT seq FROM sweeps WHERE id = $1) AND n = $2::bigint "
           "AND status = 'running' AND attempt = $3::bigint",
           {sweep_id, n, attempt});
  });
}

bool PgStore::finish_sweep(const std::string& sweep_id, const std::string& status,
                           const std::string& finished_at,
                           const std::optional<std::string>& result,
                           const std::optional<std::string>& error) {
  // Tried again after a finish that may have committed unheard of, it finds its own.
  bool retry = false;
  return retrying([&](PgConnection& c) -> bool {
    const bool again = std::exchange(retry, true);
    return c.exec(std::string("UPDATE sweeps SET status = $1, finished_at = $2, result = $3, "
                              "error = $4, started_at = COALESCE(started_at, $2) WHERE id = $5 "
                              "AND (status IN ('queued', 'running')") +
                      (again ? " OR (status = $1 AND finished_at = $2))" : ")"),
                  {status, finished_at, result, error, sweep_id})
               .affected() == 1;
  });
}

bool PgStore::cancel_sweep(const std::string& sweep_id, const std::string& finished_at) {
  bool retry = false;  // as finish_sweep()
  return retrying([&](PgConnection& c) -> bool {
    const bool again = std::exchange(retry, true);
    PgTransaction tx(c);
    const PgResult s = c.exec(
        std::string("UPDATE sweeps SET status = 'canceled', finished_at = $1 WHERE id = $2 AND "
                    "(status IN ('queued', 'running')") +
            (again ? " OR (status = 'canceled' AND finished_at = $1)) RETURNING seq"
                   : ") RETURNING seq"),
        {finished_at, sweep_id});
    if (s.rows() != 1) return false;
    c.exec("UPDATE sweep_points SET status = 'canceled' "
            "WHERE sweep_seq = $1::bigint AND status = 'queued'",
            {s.int64(0, 0)});
    tx.commit();
    return true;
  });
}

bool PgStore::remove_sweep(const std::string& sweep_id) {
  bool retry = false;
  return retrying([&](PgConnection& c) -> bool {
    const bool again = std::exchange(retry, true);
    if (c.exec("DELETE FROM sweeps WHERE id = $1 "
               "AND status IN ('succeeded', 'failed', 'canceled')",
               {sweep_id})
            .affected() == 1) {
      return true;
    }
    // As remove(): on a retry, gone means deleted (by the attempt whose commit went unheard).
    return again &&
           c.exec("SELECT 1 FROM sweeps WHERE id = $1", {sweep_id}).rows() == 0;
  });
}

std::vector<PointRecord> PgStore::points(const std::string& sweep_id, std::int64_t from,
                                         std::int64_t limit) {
  return retrying([&](PgConnection& c) -> std::vector<PointRecord> {
    const PgResult r = c.exec(
        "SELECT p.n, p.vals, p.status, p.metrics, p.error, p.samples, p.attempt "
        "FROM sweep_points p JOIN sweeps w ON w.seq = p.sweep_seq "
        "WHERE w.id = $1 AND p.n >= $2::bigint ORDER BY p.n LIMIT $3::bigint",
        {sweep_id, from, limit});
    std::vector<PointRecord> out;
    out.reserve(static_cast<std::size_t>(r.rows()));
    for (int i = 0; i < r.rows(); ++i) out.push_back(read_point(r, i));
    return out;
  });
}

std::map<std::string, std::int64_t> PgStore::point_counts(const std::string& sweep_id) {
  return retrying([&](PgConnection& c) -> std::map<std::string, std::int64_t> {
    return status_counts(
        c.exec("SELECT p.status, COUNT(*) FROM sweep_points p JOIN sweeps w ON w.seq = p.sweep_seq "
                "WHERE w.id = $1 GROUP BY p.status",
                {sweep_id}));
  });
}

std::vector<std::string> PgStore::recover_sweeps() {
  // As recover(): other nodes may be running points.
  reap_expired();
  return active_sweeps();
}

}  // namespace smcsim::server
