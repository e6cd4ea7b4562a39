// The sweep half of SqliteStore: the sweeps and sweep_points tables (schema version 2).
#include "store/sqlite_store.hpp"

#include <algorithm>

namespace smcsim::server {
namespace {

constexpr const char* kSweepColumns =
    "seq, id, name, mode, status, spec, total, created_at, started_at, finished_at, result, error, "
    "idempotency_key";

SweepRecord read_sweep(const Statement& s) {
  SweepRecord r;
  r.seq = s.column_int(0);
  r.id = s.column_text(1);
  r.name = s.column_optional_text(2);
  r.mode = s.column_text(3);
  r.status = s.column_text(4);
  r.spec = s.column_text(5);
  r.total = s.column_int(6);
  r.created_at = s.column_text(7);
  r.started_at = s.column_optional_text(8);
  r.finished_at = s.column_optional_text(9);
  r.result = s.column_optional_text(10);
  r.error = s.column_optional_text(11);
  r.idempotency_key = s.column_optional_text(12);
  return r;
}

constexpr const char* kPointColumns =
    "p.n, p.vals, p.status, p.metrics, p.error, p.samples, p.attempt";

PointRecord read_point(const Statement& s) {
  PointRecord p;
  p.n = s.column_int(0);
  p.values = s.column_text(1);
  p.status = s.column_text(2);
  p.metrics = s.column_optional_text(3);
  p.error = s.column_optional_text(4);
  p.samples = s.column_optional_text(5);
  p.attempt = s.column_int(6);
  return p;
}

// Queued points n = first, first + 1, ... of the sweep `seq` (inside the caller's transaction).
void insert_points(StatementCache& statements, std::int64_t seq, std::int64_t first,
                   const std::vector<std::string>& values) {
  static constexpr const char* kPut =
      "INSERT INTO sweep_points (sweep_seq, n, vals, status) VALUES (?, ?, ?, 'queued')";
  StatementCache::Lease put = statements.get(kPut);
  for (std::size_t i = 0; i < values.size(); ++i) {
    put->reset();
    put->bind(1, seq).bind(2, first + static_cast<std::int64_t>(i)).bind(3, values[i]);
    put->step();
  }
}

}  // namespace

SweepRecord SqliteStore::insert_sweep(const SweepRecord& sweep,
                                   const std::vector<std::string>& values) {
  std::lock_guard lock(mutex_);
  Transaction tx(db_, statements_);
  if (sweep.idempotency_key) {
    Statement existing(
        db_, std::string("SELECT ") + kSweepColumns + " FROM sweeps WHERE idempotency_key = ?");
    existing.bind(1, *sweep.idempotency_key);
    if (existing.step()) return read_sweep(existing);
  }
  Statement s(db_,
              "INSERT INTO sweeps (id, name, mode, status, spec, total, created_at, "
              "idempotency_key) VALUES (?, ?, ?, 'queued', ?, ?, ?, ?) RETURNING seq");
  s.bind(1, sweep.id).bind_optional(2, sweep.name).bind(3, sweep.mode).bind(4, sweep.spec);
  s.bind(5, sweep.total).bind(6, sweep.created_at).bind_optional(7, sweep.idempotency_key);
  s.step();
  const std::int64_t seq = s.column_int(0);
  while (s.step()) {
  }
  insert_points(statements_, seq, 0, values);
  Statement back(db_, std::string("SELECT ") + kSweepColumns + " FROM sweeps WHERE seq = ?");
  back.bind(1, seq);
  back.step();
  SweepRecord record = read_sweep(back);
  tx.commit();
  return record;
}

std::optional<SweepRecord> SqliteStore::find_sweep(const std::string& id) {
  // Prepared once: a worker asks at the end of every study generation, and GET and ?wait= of
  // a sweep ask too.
  static const std::string kFind =
      std::string("SELECT ") + kSweepColumns + " FROM sweeps WHERE id = ?";
  std::lock_guard lock(read_mutex_);
  StatementCache::Lease s = read_statements_.get(kFind.c_str());
  s->bind(1, id);
  if (!s->step()) return std::nullopt;
  return read_sweep(*s);
}

std::optional<SweepRecord> SqliteStore::find_sweep_by_key(const std::string& idempotency_key) {
  std::lock_guard lock(read_mutex_);
  Statement s(read_db_,
              std::string("SELECT ") + kSweepColumns + " FROM sweeps WHERE idempotency_key = ?");
  s.bind(1, idempotency_key);
  if (!s.step()) return std::nullopt;
  return read_sweep(s);
}

std::vector<SweepRecord> SqliteStore::list_sweeps(int limit, std::optional<std::int64_t> before_seq) {
  std::lock_guard lock(read_mutex_);
  Statement s(read_db_, std::string("SELECT ") + kSweepColumns +
                            " FROM sweeps WHERE seq < ? ORDER BY seq DESC LIMIT ?");
  s.bind(1, before_seq.value_or(INT64_MAX)).bind(2, static_cast<std::int64_t>(limit));
  std::vector<SweepRecord> out;
  while (s.step()) out.push_back(read_sweep(s));
  return out;
}

std::vector<PointRecord> SqliteStore::claim_points(const std::string& sweep_id,
                                                   const std::optional<std::string>& started_at,
                                                   int limit) {
  std::lock_guard lock(mutex_);
  return claim_points_locked(sweep_id, started_at, limit);
}

std::vector<PointRecord> SqliteStore::claim_points_locked(
    const std::string& sweep_id, const std::optional<std::string>& started_at, int limit) {
  // One statement, so one implicit transaction and no BEGIN/COMMIT pair: a sweep runs this
  // and finish_points once every one or two points, and every prepare and commit saved is a
  // few per cent of a point (BM_SweepPoints).
  static constexpr const char* kClaim =
      "UPDATE sweep_points SET status = 'running', attempt = attempt + 1, lease_until = ?3 "
      "WHERE sweep_seq = (SELECT seq FROM sweeps WHERE id = ?1 AND status IN ('queued', 'running')) "
      "AND n IN (SELECT p.n FROM sweep_points p WHERE p.sweep_seq = "
      "(SELECT seq FROM sweeps WHERE id = ?1) AND p.status = 'queued' ORDER BY p.n LIMIT ?2) "
      "RETURNING n, vals, status, metrics, error, samples, attempt";
  std::vector<PointRecord> points;
  {
    StatementCache::Lease s = statements_.get(kClaim);
    s->bind(1, sweep_id).bind(2, static_cast<std::int64_t>(limit)).bind(3, lease_deadline());
    while (s->step()) points.push_back(read_point(*s));
  }
  // RETURNING gives the rows in no promised order.
  std::sort(points.begin(), points.end(),
            [](const PointRecord& a, const PointRecord& b) { return a.n < b.n; });
  if (points.empty() || !started_at) return points;
  static constexpr const char* kStart =
      "UPDATE sweeps SET status = 'running', started_at = ? WHERE id = ? AND status = 'queued'";
  StatementCache::Lease start = statements_.get(kStart);
  start->bind(1, *started_at).bind(2, sweep_id);
  start->step();
  return points;
}

std::vector<std::string> SqliteStore::active_sweeps() {
  // Prepared once: the watcher asks every second.
  static constexpr const char* kActive =
      "SELECT id FROM sweeps WHERE status IN ('queued', 'running') ORDER BY seq";
  std::lock_guard lock(read_mutex_);
  StatementCache::Lease s = read_statements_.get(kActive);
  std::vector<std::string> ids;
  while (s->step()) ids.push_back(s->column_text(0));
  return ids;
}

std::int64_t SqliteStore::plan_points(const std::string& sweep_id, std::int64_t from,
                                      const PlanPoints& plan) {
  std::lock_guard lock(mutex_);
  // BEGIN IMMEDIATE takes the write lock: the planner reads the points no one else can change.
  Transaction tx(db_, statements_);
  // Prepared once: a study plans every generation.
  static constexpr const char* kActive =
      "SELECT seq FROM sweeps WHERE id = ? AND status IN ('queued', 'running')";
  static const std::string kFrom = std::string("SELECT ") + kPointColumns +
                                   " FROM sweep_points p WHERE p.sweep_seq = ? AND p.n >= ? "
                                   "ORDER BY p.n";
  static constexpr const char* kCount = "SELECT COUNT(*) FROM sweep_points WHERE sweep_seq = ?";
  std::int64_t seq = 0;
  {
    StatementCache::Lease active = statements_.get(kActive);
    active->bind(1, sweep_id);
    if (!active->step()) return 0;
    seq = active->column_int(0);
  }
  std::vector<PointRecord> stored;
  std::int64_t next = 0;  // the n of the first point appended
  {
    StatementCache::Lease s = statements_.get(kFrom.c_str());
    s->bind(1, seq).bind(2, from);
    while (s->step()) stored.push_back(read_point(*s));
    StatementCache::Lease count = statements_.get(kCount);
    count->bind(1, seq);
    count->step();
    next = count->column_int(0);
  }
  const std::vector<std::string> values = plan(stored);
  if (values.empty()) return 0;
  insert_points(statements_, seq, next, values);
  tx.commit();
  return static_cast<std::int64_t>(values.size());
}

std::size_t SqliteStore::finish_points(const std::string& sweep_id,
                                       const std::vector<PointResult>& results) {
  std::lock_guard lock(mutex_);
  return finish_points_locked(sweep_id, results);
}

Store::FinishedAndClaimed SqliteStore::finish_and_claim_points(
    const std::string& sweep_id, const std::vector<PointResult>& results, int limit) {
  std::lock_guard lock(mutex_);
  Transaction tx(db_, statements_);
  FinishedAndClaimed out;
  out.stored = finish_points_locked(sweep_id, results);
  out.claimed = claim_points_locked(sweep_id, std::nullopt, limit);
  tx.commit();
  return out;
}

std::size_t SqliteStore::finish_points_locked(const std::string& sweep_id,
                                              const std::vector<PointResult>& results) {
  // One statement for one point and for a pair: alone, its own implicit transaction without
  // a BEGIN/COMMIT pair; inside finish_and_claim_points(), part of that one. Each point is
  // written only while it is running under its claim (fencing).
  static constexpr const char* kFinish =
      "UPDATE sweep_points SET status = ?, metrics = ?, error = ?, samples = ?, "
      "lease_until = NULL WHERE sweep_seq = (SELECT seq FROM sweeps WHERE id = ?) AND n = ? "
      "AND status = 'running' AND attempt = ?";
  static constexpr const char* kFinishTwo =
      "UPDATE sweep_points SET status = v.column3, metrics = v.column4, error = v.column5, "
      "samples = v.column6, lease_until = NULL "
      "FROM (VALUES (?, ?, ?, ?, ?, ?), (?, ?, ?, ?, ?, ?)) AS v "
      "WHERE sweep_points.sweep_seq = (SELECT seq FROM sweeps WHERE id = ?) "
      "AND sweep_points.n = v.column1 AND sweep_points.status = 'running' "
      "AND sweep_points.attempt = v.column2";
  if (results.size() == 2) {
    StatementCache::Lease s = statements_.get(kFinishTwo);
    int at = 1;
    for (const PointResult& r : results) {
      s->bind(at, r.n).bind(at + 1, r.attempt).bind(at + 2, r.status);
      s->bind_optional(at + 3, r.metrics).bind_optional(at + 4, r.error);
      s->bind_optional(at + 5, r.samples);
      at += 6;
    }
    s->bind(at, sweep_id);
    s->step();
    return static_cast<std::size_t>(db_.changes());
  }
  std::optional<Transaction> tx;
  if (results.size() > 1 && !db_.in_transaction()) tx.emplace(db_, statements_);
  std::size_t stored = 0;
  for (const PointResult& r : results) {
    StatementCache::Lease s = statements_.get(kFinish);
    s->bind(1, r.status).bind_optional(2, r.metrics).bind_optional(3, r.error);
    s->bind_optional(4, r.samples).bind(5, sweep_id).bind(6, r.n).bind(7, r.attempt);
    s->step();
    stored += static_cast<std::size_t>(db_.changes());
  }
  if (tx) tx->commit();
  return stored;
}

void SqliteStore::requeue_point(const std::string& sweep_id, std::int64_t n,
                                std::int64_t attempt) {
  std::lock_guard lock(mutex_);
  Statement s(db_,
              "UPDATE sweep_points SET status = 'queued', lease_until = NULL "
              "WHERE sweep_seq = (SELECT seq FROM sweeps WHERE id = ?) AND n = ? "
              "AND status = 'running' AND attempt = ?");
  s.bind(1, sweep_id).bind(2, n).bind(3, attempt);
  s.step();
}

bool SqliteStore::finish_sweep(const std::string& sweep_id, const std::string& status,
                            const std::string& finished_at,
                            const std::optional<std::string>& result,
                            const std::optional<std::string>& error) {
  std::lock_guard lock(mutex_);
  Statement s(db_,
              "UPDATE sweeps SET status = ?, finished_at = ?, result = ?, error = ?, "
              "started_at = COALESCE(started_at, ?) "
              "WHERE id = ? AND status IN ('queued', 'running')");
  s.bind(1, status).bind(2, finished_at).bind_optional(3, result).bind_optional(4, error);
  s.bind(5, finished_at).bind(6, sweep_id);
  s.step();
  return db_.changes() == 1;
}

bool SqliteStore::cancel_sweep(const std::string& sweep_id, const std::string& finished_at) {
  std::lock_guard lock(mutex_);
  Transaction tx(db_, statements_);
  Statement s(db_,
              "UPDATE sweeps SET status = 'canceled', finished_at = ? "
              "WHERE id = ? AND status IN ('queued', 'running')");
  s.bind(1, finished_at).bind(2, sweep_id);
  s.step();
  if (db_.changes() != 1) return false;
  Statement points(db_,
                   "UPDATE sweep_points SET status = 'canceled' "
                   "WHERE sweep_seq = (SELECT seq FROM sweeps WHERE id = ?) AND status = 'queued'");
  points.bind(1, sweep_id);
  points.step();
  tx.commit();
  return true;
}

bool SqliteStore::remove_sweep(const std::string& sweep_id) {
  std::lock_guard lock(mutex_);
  Statement s(db_,
              "DELETE FROM sweeps WHERE id = ? AND status IN ('succeeded', 'failed', 'canceled')");
  s.bind(1, sweep_id);
  s.step();
  return db_.changes() == 1;
}

std::vector<PointRecord> SqliteStore::points(const std::string& sweep_id, std::int64_t from,
                                          std::int64_t limit) {
  std::lock_guard lock(read_mutex_);
  Statement s(read_db_, std::string("SELECT ") + kPointColumns +
                            " FROM sweep_points p JOIN sweeps w ON w.seq = p.sweep_seq"
                            " WHERE w.id = ? AND p.n >= ? ORDER BY p.n LIMIT ?");
  s.bind(1, sweep_id).bind(2, from).bind(3, limit);
  std::vector<PointRecord> out;
  while (s.step()) out.push_back(read_point(s));
  return out;
}

std::map<std::string, std::int64_t> SqliteStore::point_counts(const std::string& sweep_id) {
  // Prepared once: a worker asks at the end of every study generation, GET of a sweep too.
  static constexpr const char* kCounts =
      "SELECT p.status, COUNT(*) FROM sweep_points p JOIN sweeps w ON w.seq = p.sweep_seq "
      "WHERE w.id = ? GROUP BY p.status";
  std::lock_guard lock(read_mutex_);
  std::map<std::string, std::int64_t> counts = zero_status_counts();
  StatementCache::Lease s = read_statements_.get(kCounts);
  s->bind(1, sweep_id);
  while (s->step()) counts[s->column_text(0)] = s->column_int(1);
  return counts;
}

std::vector<std::string> SqliteStore::recover_sweeps() {
  std::lock_guard lock(mutex_);
  Transaction tx(db_, statements_);
  db_.exec(
      "UPDATE sweep_points SET status = 'queued', lease_until = NULL WHERE status = 'running' "
      "AND sweep_seq IN (SELECT seq FROM sweeps WHERE status IN ('queued', 'running'))");
  Statement s(db_, "SELECT id FROM sweeps WHERE status IN ('queued', 'running') ORDER BY seq");
  std::vector<std::string> ids;
  while (s.step()) ids.push_back(s.column_text(0));
  tx.commit();
  return ids;
}

}  // namespace smcsim::server
