#pragma once
// The store: jobs, sweeps and their points, traces. One interface, one implementation per
// backend (sqlite_store.hpp); routes and the runner see only this. Every implementation is
// thread-safe.

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "store/trace_codec.hpp"

namespace smcsim::server {

/// A store operation failed; the message carries the database's own text.
class StoreError : public std::runtime_error {
 public:
  explicit StoreError(const std::string& message, bool full = false, bool unreachable = false)
      : std::runtime_error(message), full_(full), unreachable_(unreachable) {}
  /// The disk, or the size limit (--max-db-mb), has no room left (SQLite: SQLITE_FULL).
  [[nodiscard]] bool full() const noexcept { return full_; }
  /// The database could not be reached, or dropped the connection (PostgreSQL restarting, a
  /// network failure): trying again later may succeed.
  [[nodiscard]] bool unreachable() const noexcept { return unreachable_; }

 private:
  bool full_;
  bool unreachable_;
};

/// Store calls from the calling thread wait out a database that cannot be reached, retrying
/// with backoff for up to 10 minutes, instead of failing after about 2 s: for the runner's
/// workers, whose claims and results must not be dropped by a database restart. A no-op for
/// SQLite, which is never unreachable.
void wait_out_outages_on_this_thread();
/// Whether the calling thread asked for that.
[[nodiscard]] bool waits_out_outages();

/// Job statuses as stored and served.
inline constexpr const char* kQueued = "queued";
inline constexpr const char* kRunning = "running";
inline constexpr const char* kSucceeded = "succeeded";
inline constexpr const char* kFailed = "failed";
inline constexpr const char* kCanceled = "canceled";

/// A count of 0 for every status, for the counts a backend then fills in.
std::map<std::string, std::int64_t> zero_status_counts();

/// One row of the jobs table. JSON columns are kept as text.
struct JobRecord {
  std::int64_t seq = 0;  ///< insertion order, the pagination cursor
  std::string id;
  std::optional<std::string> name;
  std::string status;
  std::string spec;  ///< resolved job specification (JSON)
  std::optional<std::string> idempotency_key;
  std::string created_at;
  std::optional<std::string> started_at;
  std::optional<std::string> finished_at;
  std::optional<std::string> metrics;  ///< JSON
  std::optional<std::string> bounds;   ///< JSON
  std::optional<std::string> error;    ///< problem JSON
  std::int64_t samples = 0;
  std::optional<std::string> software;  ///< smcsim version that ran it (NULL before schema 4)
  /// git commit of the build that ran it (build_info.hpp; NULL before schema 5)
  std::optional<std::string> software_commit;
};

/// What a finished run leaves behind; written in one transaction with the final status.
struct JobOutcome {
  std::string status;  ///< kSucceeded, kFailed or kCanceled
  std::string finished_at;
  std::optional<std::string> metrics;
  std::optional<std::string> bounds;
  std::optional<std::string> error;
  const EncodedTrace* trace = nullptr;  ///< stored when set
  bool trace_complete = true;           ///< false: the run stopped early (diverged, canceled)
};

/// A stored trace: its header; the blocks are read one at a time (trace_block).
struct TraceInfo {
  std::int64_t job_seq = 0;
  TraceHeader header;
  bool complete = true;
  std::int64_t bytes = 0;  ///< header and blocks as stored
  /// --trace-retention dropped the blocks (trace_block finds none); the header is kept, so a
  /// re-simulation can be checked against its checksum.
  bool evicted = false;
};

/// One row of the sweeps table.
struct SweepRecord {
  std::int64_t seq = 0;
  std::string id;
  std::optional<std::string> name;
  std::string mode;    ///< grid, random, search or optimize
  std::string status;  ///< as for jobs
  std::string spec;    ///< normalized sweep request (JSON text, keys in the given order)
  std::optional<std::string> idempotency_key;
  std::int64_t total = 0;  ///< points planned (search, optimize: the most it can take)
  std::string created_at;
  std::optional<std::string> started_at;
  std::optional<std::string> finished_at;
  std::optional<std::string> result;  ///< JSON, search and optimize modes
  std::optional<std::string> error;   ///< problem JSON
};

/// One point of a sweep: its parameter values and, once run, its metrics (no trace).
struct PointRecord {
  std::int64_t n = 0;
  std::string values;  ///< JSON array, one value per varied parameter
  std::string status;
  std::optional<std::string> metrics;  ///< JSON (a study's: aggregated over its samples)
  std::optional<std::string> error;    ///< problem JSON
  std::optional<std::string> samples;  ///< JSON array, a study's robust samples
};

/// What a finished point stores.
struct PointResult {
  std::int64_t n = 0;
  std::string status;
  std::optional<std::string> metrics;
  std::optional<std::string> error;
  std::optional<std::string> samples;
};

/// The jobs and sweeps of one database. Status changes are atomic (a claim is taken by one
/// caller only); what a method returns reflects every change committed before it was called.
class Store {
 public:
  virtual ~Store() = default;

  /// Inserts a queued job. When `idempotency_key` is taken, inserts nothing and returns the
  /// job that holds it.
  virtual JobRecord insert(const std::string& id, const std::optional<std::string>& name,
                           const std::string& spec,
                           const std::optional<std::string>& idempotency_key,
                           const std::string& created_at) = 0;

  virtual std::optional<JobRecord> find(const std::string& id) = 0;
  virtual std::optional<JobRecord> find_by_key(const std::string& idempotency_key) = 0;

  /// Newest first; `before_seq` continues a page; `status` filters.
  virtual std::vector<JobRecord> list(const std::optional<std::string>& status, int limit,
                                      std::optional<std::int64_t> before_seq) = 0;

  /// queued -> running; false when the job is no longer queued (canceled meanwhile).
  virtual bool claim(const std::string& id, const std::string& started_at) = 0;
  /// queued -> canceled; false when the job was not queued.
  virtual bool cancel_queued(const std::string& id, const std::string& finished_at) = 0;
  /// running -> queued (a drain that could not wait for the run).
  virtual void requeue(const std::string& id) = 0;
  /// Final state and trace, one transaction; then, with a trace retention, evicts the oldest
  /// traces past it (a transaction of its own). A full database (StoreError::full()) with a
  /// retention first evicts the oldest traces, at least twice this trace's bytes, and tries
  /// once more; it throws when that is not enough.
  virtual void finish(const std::string& id, const JobOutcome& outcome) = 0;
  /// Deletes a finished job and its trace; false when absent or not finished.
  virtual bool remove(const std::string& id) = 0;

  /// Bytes (TraceInfo::bytes) of the traces held in full, not evicted: a running total, summed
  /// once at open. Lock-free.
  [[nodiscard]] virtual std::int64_t retained_trace_bytes() const = 0;
  /// Traces this store has evicted since it opened. Lock-free.
  [[nodiscard]] virtual std::int64_t traces_evicted() const = 0;
  /// The trace retention in bytes, or nullopt when off.
  [[nodiscard]] virtual std::optional<std::int64_t> trace_retention() const = 0;
  /// Evicts the traces of the oldest jobs (lowest seq) until those held in full take at most
  /// `cap_bytes`: their blocks are deleted, their header kept and marked evicted. At most 64
  /// traces a transaction, so that a large eviction does not hold the write lock for long.
  /// Returns how many it evicted.
  virtual std::int64_t evict_traces_over(std::int64_t cap_bytes) = 0;

  /// At start: jobs left running by a crash go back to queued; returns all queued ids, oldest
  /// first.
  virtual std::vector<std::string> recover() = 0;

  virtual std::map<std::string, std::int64_t> count_by_status() = 0;

  /// The stored trace of a job, or nullopt if none is stored.
  virtual std::optional<TraceInfo> trace_info(const std::string& id) = 0;
  /// Block `block` of the trace of the job with seq `job_seq` as stored; nullopt when gone (the
  /// job was deleted meanwhile). A short read each: a slow download holds no lock.
  virtual std::optional<std::string> trace_block(std::int64_t job_seq, std::int64_t block) = 0;

  // --- sweeps ---

  /// Inserts a queued sweep with its points (`values`, all queued; none for a search), one
  /// transaction. When its idempotency key is taken, inserts nothing and returns the sweep that
  /// holds it.
  virtual SweepRecord insert_sweep(const SweepRecord& sweep,
                                   const std::vector<std::string>& values) = 0;
  virtual std::optional<SweepRecord> find_sweep(const std::string& id) = 0;
  virtual std::optional<SweepRecord> find_sweep_by_key(const std::string& idempotency_key) = 0;
  /// Newest first, as list().
  virtual std::vector<SweepRecord> list_sweeps(int limit,
                                               std::optional<std::int64_t> before_seq) = 0;
  /// The lowest `limit` (>= 1) queued points of an active sweep -> running, in order of n;
  /// none when nothing is queued. With `started_at`, a queued sweep -> running too: a runner
  /// gives it until its first claim of the sweep succeeds, and saves the statement (a write
  /// transaction of its own) on every later claim.
  virtual std::vector<PointRecord> claim_points(const std::string& sweep_id,
                                                const std::optional<std::string>& started_at,
                                                int limit) = 0;
  /// claim_points() of one point.
  std::optional<PointRecord> claim_point(const std::string& sweep_id,
                                         const std::optional<std::string>& started_at) {
    std::vector<PointRecord> claimed = claim_points(sweep_id, started_at, 1);
    if (claimed.empty()) return std::nullopt;
    return std::move(claimed.front());
  }
  /// Appends point `n` as running (search mode plans its points one at a time).
  virtual void add_running_point(const std::string& sweep_id, std::int64_t n,
                                 const std::string& values, const std::string& started_at) = 0;
  /// Appends queued points n = first, first + 1, ... (a study's next batch), one transaction.
  virtual void add_points(const std::string& sweep_id, std::int64_t first,
                          const std::vector<std::string>& values) = 0;
  /// Stores the results of points of one sweep, in one transaction.
  virtual void finish_points(const std::string& sweep_id,
                             const std::vector<PointResult>& results) = 0;
  /// finish_points() of one point.
  void finish_point(const std::string& sweep_id, std::int64_t n, const std::string& status,
                    const std::optional<std::string>& metrics,
                    const std::optional<std::string>& error,
                    const std::optional<std::string>& samples = std::nullopt) {
    finish_points(sweep_id, {PointResult{n, status, metrics, error, samples}});
  }
  /// running -> queued (a drain).
  virtual void requeue_point(const std::string& sweep_id, std::int64_t n) = 0;
  /// Final state of an active sweep; false when it had already finished (e.g. canceled).
  virtual bool finish_sweep(const std::string& sweep_id, const std::string& status,
                            const std::string& finished_at,
                            const std::optional<std::string>& result,
                            const std::optional<std::string>& error) = 0;
  /// An active sweep and its queued points -> canceled; false when it was not active.
  virtual bool cancel_sweep(const std::string& sweep_id, const std::string& finished_at) = 0;
  /// Deletes a finished sweep and its points; false when absent or still active.
  virtual bool remove_sweep(const std::string& sweep_id) = 0;
  /// Points in order; `from`/`limit` page them.
  virtual std::vector<PointRecord> points(const std::string& sweep_id, std::int64_t from = 0,
                                          std::int64_t limit = INT64_MAX) = 0;
  /// Point `n`, or nullopt (through points(): one query on every backend).
  std::optional<PointRecord> point(const std::string& sweep_id, std::int64_t n);
  virtual std::map<std::string, std::int64_t> point_counts(const std::string& sweep_id) = 0;
  /// At start: points left running go back to queued; returns the active sweeps, oldest first.
  virtual std::vector<std::string> recover_sweeps() = 0;

  /// The database answers a query (for /readyz).
  virtual bool healthy() = 0;
};

/// How a store is opened (Config: --max-db-mb, --trace-retention).
struct StoreOptions {
  /// > 0: the database file stops growing past it (SQLite's max_page_count; SQLite only).
  std::uint64_t max_bytes = 0;
  /// The traces held in full take at most that many bytes (TraceInfo::bytes): past it the
  /// oldest jobs' traces are evicted, at open and after each finish().
  std::optional<std::int64_t> trace_retention_bytes;
};

/// `db` names a PostgreSQL database: a postgresql:// or postgres:// URI (libpq's).
bool is_postgres_url(const std::string& db);

/// `db` with any password replaced by "***" (user:password@ and password= parameters), for logs.
std::string redact_db_url(const std::string& db);

/// Opens (creating if needed) and migrates the store at `db`: a postgresql:// URI selects
/// PostgreSQL (PgStore, the database must exist), anything else is the path of a SQLite file
/// (SqliteStore). Throws StoreError when it cannot.
std::unique_ptr<Store> open_store(const std::string& db, const StoreOptions& options = {});

}  // namespace smcsim::server
