#pragma once
// Jobs, sweeps and traces in one SQLite file. Thread-safe: a writing and a reading connection,
// each behind its own mutex.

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
  /// `max_bytes` > 0 caps the file size (Database::limit_size).
  explicit JobStore(const std::string& path, std::uint64_t max_bytes = 0);

  /// Current PRAGMA user_version of the schema.
  static constexpr int kSchemaVersion = 4;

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
  /// Final state and trace, one transaction.
  void finish(const std::string& id, const JobOutcome& outcome);
  /// Deletes a finished job and its trace; false when absent or not finished.
  bool remove(const std::string& id);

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
  /// The lowest queued point of an active sweep -> running (the sweep -> running too).
  std::optional<PointRecord> claim_point(const std::string& sweep_id,
                                         const std::string& started_at);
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
  // Writes go through db_; reads through read_db_, a second connection, so that a GET never
  // waits behind a worker writing a trace: in WAL mode a reader sees every committed
  // transaction and does not block the writer.
  std::mutex mutex_;
  Database db_;
  // The writer's statements on a sweep point's path (claim, finish), prepared once; under
  // mutex_. Declared after db_ so they are finalized before it closes.
  StatementCache statements_{db_};
  std::mutex read_mutex_;
  Database read_db_;
  // Last: stops its thread before the connections close.
  WalCheckpointer checkpointer_;
};

}  // namespace smcsim::server
