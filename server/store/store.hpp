#pragma once
// The store: jobs, sweeps and their points, traces. One interface, one implementation per
// backend (sqlite_store.hpp); routes and the runner see only this. Every implementation is
// thread-safe.

#include <chrono>
#include <cstdint>
#include <functional>
#include <limits>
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
  /// Of a running job: the fraction done (0..1) its node last published (publish_progress()),
  /// for requests that another node answers. None before the first, and on a store that one
  /// node serves (that node's runner knows).
  std::optional<double> progress;
};

/// A job taken from the queue (Store::claim_jobs()): `attempt` is the claim token its result
/// must carry. Each claim of a job counts one attempt; a result written under an older attempt
/// (a node that lost its lease and has not noticed) is refused (fencing).
struct JobClaim {
  std::string id;
  std::int64_t attempt = 0;
};

/// How far a running job has got (0..1 of its duration), as the node that runs it sees it.
struct JobProgress {
  JobClaim claim;
  double progress = 0.0;
};

/// A running point held under a claim (PointRecord::attempt).
struct PointClaim {
  std::string sweep_id;
  std::int64_t n = 0;
  std::int64_t attempt = 0;
};

/// The running work of one node, as its claims.
struct HeldWork {
  std::vector<JobClaim> jobs;
  std::vector<PointClaim> points;
  [[nodiscard]] bool empty() const { return jobs.empty() && points.empty(); }
};

/// What a finished run leaves behind; written in one transaction with the final status.
struct JobOutcome {
  std::int64_t attempt = 0;  ///< the claim it ran under (JobClaim::attempt)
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
  std::int64_t attempt = 0;            ///< claims of it so far; a running point's claim token
};

/// What a finished point stores.
struct PointResult {
  std::int64_t n = 0;
  std::int64_t attempt = 0;  ///< the claim it ran under (PointRecord::attempt)
  std::string status;
  std::optional<std::string> metrics;
  std::optional<std::string> error;
  std::optional<std::string> samples;
};

/// A `queue_limit` for Store::insert() that never refuses: for tools and tests (the server
/// always passes its --queue-limit).
inline constexpr std::int64_t kUnlimitedQueue = std::numeric_limits<std::int64_t>::max();

/// The jobs and sweeps of one database, and its queue. Status changes are atomic (a claim is
/// taken by one caller only, across every node on the database); what a method returns
/// reflects every change committed before it was called.
///
/// Claims are leases: a claimed job or point is held until now + lease() and its holder renews
/// the lease (renew_leases()) while it runs. Work whose lease expired (its node died or stalled)
/// goes back to the queue (reap_expired()) and is claimed again under the next attempt; a
/// result is stored only under the attempt that is current (finish(), finish_points()).
class Store {
 public:
  virtual ~Store() = default;

  /// Inserts a queued job unless `queue_limit` jobs are queued already, on every node: nullopt
  /// then (the --queue-limit refusal). The count and the insert are one step across all
  /// connections and nodes, so concurrent inserts never pass the limit together. When `id` is
  /// there already (a retry) or `idempotency_key` is taken, inserts nothing and returns that
  /// job, however full the queue. `shape` (LoopShape's key) lets claim_jobs() hand out two
  /// jobs that can share one step loop; nullopt: the job is claimed alone.
  virtual std::optional<JobRecord> insert(const std::string& id,
                                          const std::optional<std::string>& name,
                                          const std::string& spec,
                                          const std::optional<std::string>& idempotency_key,
                                          const std::string& created_at,
                                          const std::optional<std::string>& shape,
                                          std::int64_t queue_limit) = 0;

  virtual std::optional<JobRecord> find(const std::string& id) = 0;
  virtual std::optional<JobRecord> find_by_key(const std::string& idempotency_key) = 0;

  /// Newest first; `before_seq` continues a page; `status` filters.
  virtual std::vector<JobRecord> list(const std::optional<std::string>& status, int limit,
                                      std::optional<std::int64_t> before_seq) = 0;

  /// The oldest queued job -> running under a new attempt and lease; with `limit` 2, the next
  /// queued job too when it has the same (non-null) shape. Empty when nothing is queued.
  virtual std::vector<JobClaim> claim_jobs(const std::string& started_at, int limit) = 0;
  /// queued -> canceled; false when the job was not queued.
  virtual bool cancel_queued(const std::string& id, const std::string& finished_at) = 0;
  /// Asks the node that runs the job to stop it (stop_requests()); false when it is not running.
  virtual bool request_cancel(const std::string& id) = 0;
  /// running -> queued (a drain that could not wait for the run), under the claim `attempt`.
  virtual void requeue(const std::string& id, std::int64_t attempt) = 0;
  /// Final state and trace, one transaction, when the job is still running under
  /// `outcome.attempt`; false (nothing written) when it is not: its lease was lost and the job
  /// claimed again, or it was deleted. Then, with a trace retention, evicts the oldest traces
  /// past it (a transaction of its own). A full database (StoreError::full()) with a retention
  /// first evicts the oldest traces, at least twice this trace's bytes, and tries once more; it
  /// throws when that is not enough.
  virtual bool finish(const std::string& id, const JobOutcome& outcome) = 0;
  /// Deletes a finished job and its trace; false when absent or not finished. A call retried
  /// inside the store after a commit it did not hear of answers true when the job is gone.
  virtual bool remove(const std::string& id) = 0;

  /// How long a claim is held without renewal (StoreOptions::lease).
  [[nodiscard]] virtual std::chrono::milliseconds lease() const = 0;
  /// Extends the leases of `held` to now + lease(); returns the claims of it that are no longer
  /// held (claimed again by another node after they expired, canceled, or deleted).
  virtual HeldWork renew_leases(const HeldWork& held) = 0;
  /// The claims of `held` whose work should stop: a job asked to cancel (request_cancel()), a
  /// point of a sweep that was canceled, or a claim no longer held. Reads only.
  virtual HeldWork stop_requests(const HeldWork& held) = 0;
  /// Makes the progress of jobs this node runs readable from every node (JobRecord::progress),
  /// each only under its current claim. A store that one node serves may keep nothing: GET
  /// and event streams there read the runner's own.
  virtual void publish_progress(const std::vector<JobProgress>& running) = 0;
  /// Running jobs and points of active sweeps whose lease expired -> queued, on any node.
  /// Returns how many.
  virtual std::int64_t reap_expired() = 0;
  /// Jobs queued now, on every node.
  virtual std::int64_t count_queued() = 0;
  /// Calls `on_work` (from a thread of the store's) when another process may have added work:
  /// a job or point queued, a sweep created, a cancel requested; and `on_change` with the id of
  /// a job or sweep whose status another process (or this one) changed, so that requests
  /// waiting here for it (?wait=, event streams) answer at once. Nothing on a store that only
  /// this process writes. Empty functions unsubscribe.
  virtual void subscribe(std::function<void()> on_work,
                         std::function<void(const std::string& id)> on_change) {
    (void)on_work;
    (void)on_change;
  }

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

  /// At start: work that a previous process left running and no live process holds goes back
  /// to queued (SQLite: all of it, since one process owns the file; PostgreSQL: work whose lease
  /// expired). Returns how many jobs it re-queued.
  virtual std::int64_t recover() = 0;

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
  /// The ids of the queued and running sweeps, oldest first.
  virtual std::vector<std::string> active_sweeps() = 0;
  /// Runs `admit` (a new sweep's check against the sweep bounds, and its insert_sweep()) while
  /// no other process admits one, so that sweeps posted on several nodes at once cannot pass
  /// the bounds together; false, without running it, when another process held the admission
  /// for longer than a few seconds (a node stalled in it). Here: at once, for a store that one
  /// process writes (its runner orders its own admissions).
  virtual bool admit_sweep(const std::function<void()>& admit) {
    admit();
    return true;
  }
  /// The lowest `limit` (>= 1) queued points of an active sweep -> running, each under a new
  /// attempt and lease, in order of n; none when nothing is queued. With `started_at`, a queued
  /// sweep -> running too: a runner gives it until its first claim of the sweep succeeds, and
  /// saves the statement (a write transaction of its own) on every later claim.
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
  /// Plans a search's or a study's next points, one planner at a time across every node: under
  /// the sweep's row lock, calls `plan` with its points n >= `from` (in order of n) and appends
  /// the values it returns as queued points after the last. Returns how many it appended (0 when
  /// the sweep is no longer active).
  using PlanPoints = std::function<std::vector<std::string>(const std::vector<PointRecord>&)>;
  virtual std::int64_t plan_points(const std::string& sweep_id, std::int64_t from,
                                   const PlanPoints& plan) = 0;
  /// Stores the results of points of one sweep, in one transaction, each only while the point
  /// is running under its `attempt`. Returns how many it stored; the others were refused.
  virtual std::size_t finish_points(const std::string& sweep_id,
                                    const std::vector<PointResult>& results) = 0;
  /// What finish_and_claim_points() did: how many results it stored, and the points it
  /// claimed after them.
  struct FinishedAndClaimed {
    std::size_t stored = 0;
    std::vector<PointRecord> claimed;
  };
  /// finish_points(), then claim_points(sweep_id, nullopt, limit), in one transaction: a worker
  /// that goes on with the same sweep commits once a pair of points instead of twice.
  virtual FinishedAndClaimed finish_and_claim_points(const std::string& sweep_id,
                                                     const std::vector<PointResult>& results,
                                                     int limit) = 0;
  /// finish_points() of one point; false when refused.
  bool finish_point(const std::string& sweep_id, std::int64_t n, std::int64_t attempt,
                    const std::string& status, const std::optional<std::string>& metrics,
                    const std::optional<std::string>& error,
                    const std::optional<std::string>& samples = std::nullopt) {
    return finish_points(sweep_id, {PointResult{n, attempt, status, metrics, error, samples}}) == 1;
  }
  /// running -> queued (a drain), under the claim `attempt`.
  virtual void requeue_point(const std::string& sweep_id, std::int64_t n,
                             std::int64_t attempt) = 0;
  /// Final state of an active sweep; false when it had already finished (e.g. canceled).
  virtual bool finish_sweep(const std::string& sweep_id, const std::string& status,
                            const std::string& finished_at,
                            const std::optional<std::string>& result,
                            const std::optional<std::string>& error) = 0;
  /// An active sweep and its queued points -> canceled; false when it was not active.
  virtual bool cancel_sweep(const std::string& sweep_id, const std::string& finished_at) = 0;
  /// Deletes a finished sweep and its points; false when absent or still active. As remove(), a
  /// call retried after a commit it did not hear of answers true when the sweep is gone.
  virtual bool remove_sweep(const std::string& sweep_id) = 0;
  /// Points in order; `from`/`limit` page them.
  virtual std::vector<PointRecord> points(const std::string& sweep_id, std::int64_t from = 0,
                                          std::int64_t limit = INT64_MAX) = 0;
  /// Point `n`, or nullopt (through points(): one query on every backend).
  std::optional<PointRecord> point(const std::string& sweep_id, std::int64_t n);
  virtual std::map<std::string, std::int64_t> point_counts(const std::string& sweep_id) = 0;
  /// At start: points left running that no live process holds go back to queued (as
  /// recover()); returns the active sweeps, oldest first.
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
  /// How long a claim of a job or point holds without renewal (--lease).
  std::chrono::milliseconds lease{10'000};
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
