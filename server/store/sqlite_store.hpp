#pragma once
// Jobs, sweeps and traces in one SQLite file. Thread-safe: a writing and a reading connection,
// each behind its own mutex.

#include <atomic>
#include <cstdint>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "smcsim/trace.hpp"
#include "store/checkpointer.hpp"
#include "store/sqlite.hpp"
#include "store/trace_codec.hpp"

namespace smcsim::server {

/// Job statuses as stored and served.
inline constexpr const char* kQueued = "queued";
inline constexpr const char* kRunning = "running";
inline constexpr const char* kSucceeded = "succeeded";
inline constexpr const char* kFailed = "failed";
inline constexpr const char* kCanceled = "canceled";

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

class JobStore {
 public:
  /// Opens (creating if needed) and migrates the database to the current schema version;
  /// `max_bytes` > 0 caps the file size (Database::limit_size). With `trace_retention_bytes`
  /// (--trace-retention) the traces held in full take at most that many bytes (TraceInfo::
  /// bytes): past it the oldest jobs' traces are evicted, at open and after each finish(), and
  /// a write that finds the database full evicts the oldest traces and is tried once more.
  explicit JobStore(const std::string& path, std::uint64_t max_bytes = 0,
                    std::optional<std::int64_t> trace_retention_bytes = std::nullopt);

  /// Current PRAGMA user_version of the schema.
  static constexpr int kSchemaVersion = 5;

  /// Inserts a queued job. When `idempotency_key` is taken, inserts nothing and returns the
  /// job that holds it.
  JobRecord insert(const std::string& id, const std::optional<std::string>& name,
                   const std::string& spec, const std::optional<std::string>& idempotency_key,
                   const std::string& created_at);

  std::optional<JobRecord> find(const std::string& id);
  std::optional<JobRecord> find_by_key(const std::string& idempotency_key);

  /// Newest first; `before_seq` continues a page; `status` filters.
  std::vector<JobRecord> list(const std::optional<std::string>& status, int limit,
                              std::optional<std::int64_t> before_seq);

  /// queued -> running; false when the job is no longer queued (canceled meanwhile).
  bool claim(const std::string& id, const std::string& started_at);
  /// queued -> canceled; false when the job was not queued.
  bool cancel_queued(const std::string& id, const std::string& finished_at);
  /// running -> queued (a drain that could not wait for the run).
  void requeue(const std::string& id);
  /// Final state and trace, one transaction; then, with a trace retention, evicts the oldest
  /// traces past it (a transaction of its own). A full database (StoreError::full()) with a
  /// retention first evicts the oldest traces, at least twice this trace's bytes, and tries
  /// once more; it throws when that is not enough.
  void finish(const std::string& id, const JobOutcome& outcome);
  /// Deletes a finished job and its trace; false when absent or not finished.
  bool remove(const std::string& id);

  /// Bytes (TraceInfo::bytes) of the traces held in full, not evicted: a running total, summed
  /// once at open. Lock-free.
  [[nodiscard]] std::int64_t retained_trace_bytes() const { return retained_bytes_.load(); }
  /// Traces this store has evicted since it opened. Lock-free.
  [[nodiscard]] std::int64_t traces_evicted() const { return evicted_count_.load(); }
  /// The trace retention in bytes, or nullopt when off.
  [[nodiscard]] std::optional<std::int64_t> trace_retention() const { return retention_; }
  /// Evicts the traces of the oldest jobs (lowest seq) until those held in full take at most
  /// `cap_bytes`: their blocks are deleted, their header kept and marked evicted. At most 64
  /// traces a transaction, so that a large eviction does not hold the write lock for long.
  /// Returns how many it evicted.
  std::int64_t evict_traces_over(std::int64_t cap_bytes);

  /// At start: jobs left running by a crash go back to queued; returns all queued ids, oldest
  /// first.
  std::vector<std::string> recover();

  std::map<std::string, std::int64_t> count_by_status();

  /// The stored trace of a job, or nullopt if none is stored.
  std::optional<TraceInfo> trace_info(const std::string& id);
  /// Block `block` of the trace of the job with seq `job_seq` as stored; nullopt when gone (the
  /// job was deleted meanwhile). A short read each: a slow download holds no lock.
  std::optional<std::string> trace_block(std::int64_t job_seq, std::int64_t block);

  // --- sweeps (store/sweep_store.cpp) ---

  /// Inserts a queued sweep with its points (`values`, all queued; none for a search), one
  /// transaction. When its idempotency key is taken, inserts nothing and returns the sweep that
  /// holds it.
  SweepRecord insert_sweep(const SweepRecord& sweep, const std::vector<std::string>& values);
  std::optional<SweepRecord> find_sweep(const std::string& id);
  std::optional<SweepRecord> find_sweep_by_key(const std::string& idempotency_key);
  /// Newest first, as list().
  std::vector<SweepRecord> list_sweeps(int limit, std::optional<std::int64_t> before_seq);
  /// The lowest queued point of an active sweep -> running. With `started_at`, a queued sweep
  /// -> running too: a runner gives it until its first claim of the sweep succeeds, and
  /// saves the statement (a write transaction of its own) on every later point.
  std::optional<PointRecord> claim_point(const std::string& sweep_id,
                                         const std::optional<std::string>& started_at);
  /// Appends point `n` as running (search mode plans its points one at a time).
  void add_running_point(const std::string& sweep_id, std::int64_t n, const std::string& values,
                         const std::string& started_at);
  /// Appends queued points n = first, first + 1, ... (a study's next batch), one transaction.
  void add_points(const std::string& sweep_id, std::int64_t first,
                  const std::vector<std::string>& values);
  void finish_point(const std::string& sweep_id, std::int64_t n, const std::string& status,
                    const std::optional<std::string>& metrics,
                    const std::optional<std::string>& error,
                    const std::optional<std::string>& samples = std::nullopt);
  /// running -> queued (a drain).
  void requeue_point(const std::string& sweep_id, std::int64_t n);
  /// Final state of an active sweep; false when it had already finished (e.g. canceled).
  bool finish_sweep(const std::string& sweep_id, const std::string& status,
                    const std::string& finished_at, const std::optional<std::string>& result,
                    const std::optional<std::string>& error);
  /// An active sweep and its queued points -> canceled; false when it was not active.
  bool cancel_sweep(const std::string& sweep_id, const std::string& finished_at);
  /// Deletes a finished sweep and its points; false when absent or still active.
  bool remove_sweep(const std::string& sweep_id);
  /// Points in order; `from`/`limit` page them.
  std::vector<PointRecord> points(const std::string& sweep_id, std::int64_t from = 0,
                                  std::int64_t limit = INT64_MAX);
  std::optional<PointRecord> point(const std::string& sweep_id, std::int64_t n);
  std::map<std::string, std::int64_t> point_counts(const std::string& sweep_id);
  /// At start: points left running go back to queued; returns the active sweeps, oldest first.
  std::vector<std::string> recover_sweeps();

  /// The database answers a query (for /readyz).
  bool healthy();

 private:
  void migrate();
  // The bodies of insert() and finish(), under mutex_, one transaction each.
  JobRecord insert_locked(const std::string& id, const std::optional<std::string>& name,
                          const std::string& spec,
                          const std::optional<std::string>& idempotency_key,
                          const std::string& created_at);
  void finish_locked(const std::string& id, const JobOutcome& outcome);
  // Under mutex_: evicts the oldest traces until at most `target_bytes` are held.
  std::int64_t evict_locked(std::int64_t target_bytes);
  // Under mutex_, after `write` failed with a full database: evicts the oldest traces, at least
  // `bytes` of them, and returns whether there was any to evict (then `write` is tried again).
  bool make_room_locked(std::int64_t bytes);
  // Writes go through db_; reads through read_db_, a second connection, so that a GET never
  // waits behind a worker writing a trace: in WAL mode a reader sees every committed
  // transaction and does not block the writer.
  std::mutex mutex_;
  Database db_;
  // The writer's statements on a job's and a sweep point's path, prepared once; under
  // mutex_. Declared after db_ so they are finalized before it closes.
  StatementCache statements_{db_};
  std::mutex read_mutex_;
  Database read_db_;
  // The reader's statements of a job's GETs; under read_mutex_.
  StatementCache read_statements_{read_db_};
  const std::optional<std::int64_t> retention_;
  // Changed under mutex_, after the transaction that changed the traces committed.
  std::atomic<std::int64_t> retained_bytes_{0};
  std::atomic<std::int64_t> evicted_count_{0};
  // Last: stops its thread before the connections close.
  WalCheckpointer checkpointer_;
};

}  // namespace smcsim::server
