#pragma once
// The SQLite store: jobs, sweeps and traces in one file. Thread-safe: a writing and a reading
// connection, each behind its own mutex. Its SQL is in sqlite_store.cpp and
// sqlite_sweep_store.cpp.

#include <atomic>
#include <chrono>
#include <cstdint>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "smcsim/trace.hpp"
#include "store/checkpointer.hpp"
#include "store/sqlite.hpp"
#include "store/store.hpp"
#include "store/trace_codec.hpp"

namespace smcsim::server {

class SqliteStore final : public Store {
 public:
  /// Opens (creating if needed) and migrates the database to the current schema version;
  /// `max_bytes` > 0 caps the file size (Database::limit_size). With `trace_retention_bytes`
  /// (--trace-retention) the traces held in full take at most that many bytes (TraceInfo::
  /// bytes): past it the oldest jobs' traces are evicted, at open and after each finish(), and
  /// a write that finds the database full evicts the oldest traces and is tried once more.
  explicit SqliteStore(const std::string& path, std::uint64_t max_bytes = 0,
                       std::optional<std::int64_t> trace_retention_bytes = std::nullopt,
                       std::chrono::milliseconds lease = std::chrono::milliseconds(10'000));

  /// Current PRAGMA user_version of the schema.
  static constexpr int kSchemaVersion = 6;

  // Store
  std::optional<JobRecord> insert(const std::string& id, const std::optional<std::string>& name,
                                  const std::string& spec,
                                  const std::optional<std::string>& idempotency_key,
                                  const std::string& created_at,
                                  const std::optional<std::string>& shape,
                                  std::int64_t queue_limit) override;
  std::optional<JobRecord> find(const std::string& id) override;
  std::optional<JobRecord> find_by_key(const std::string& idempotency_key) override;
  std::vector<JobRecord> list(const std::optional<std::string>& status, int limit,
                              std::optional<std::int64_t> before_seq) override;
  std::vector<JobClaim> claim_jobs(const std::string& started_at, int limit) override;
  bool cancel_queued(const std::string& id, const std::string& finished_at) override;
  bool request_cancel(const std::string& id) override;
  void requeue(const std::string& id, std::int64_t attempt) override;
  bool finish(const std::string& id, const JobOutcome& outcome) override;
  [[nodiscard]] std::chrono::milliseconds lease() const override { return lease_; }
  HeldWork renew_leases(const HeldWork& held) override;
  HeldWork stop_requests(const HeldWork& held) override;
  /// Nothing: one node serves a SQLite database, and its runner answers for its jobs.
  void publish_progress(const std::vector<JobProgress>& /*running*/) override {}
  std::int64_t reap_expired() override;
  std::int64_t count_queued() override;
  bool remove(const std::string& id) override;
  [[nodiscard]] std::int64_t retained_trace_bytes() const override {
    return retained_bytes_.load();
  }
  [[nodiscard]] std::int64_t traces_evicted() const override { return evicted_count_.load(); }
  [[nodiscard]] std::optional<std::int64_t> trace_retention() const override { return retention_; }
  std::int64_t evict_traces_over(std::int64_t cap_bytes) override;
  std::int64_t recover() override;
  std::map<std::string, std::int64_t> count_by_status() override;
  std::optional<TraceInfo> trace_info(const std::string& id) override;
  std::optional<std::string> trace_block(std::int64_t job_seq, std::int64_t block) override;
  SweepRecord insert_sweep(const SweepRecord& sweep,
                           const std::vector<std::string>& values) override;
  std::optional<SweepRecord> find_sweep(const std::string& id) override;
  std::optional<SweepRecord> find_sweep_by_key(const std::string& idempotency_key) override;
  std::vector<SweepRecord> list_sweeps(int limit, std::optional<std::int64_t> before_seq) override;
  std::vector<std::string> active_sweeps() override;
  std::vector<PointRecord> claim_points(const std::string& sweep_id,
                                        const std::optional<std::string>& started_at,
                                        int limit) override;
  std::int64_t plan_points(const std::string& sweep_id, std::int64_t from,
                           const PlanPoints& plan) override;
  std::size_t finish_points(const std::string& sweep_id,
                            const std::vector<PointResult>& results) override;
  FinishedAndClaimed finish_and_claim_points(const std::string& sweep_id,
                                             const std::vector<PointResult>& results,
                                             int limit) override;
  void requeue_point(const std::string& sweep_id, std::int64_t n, std::int64_t attempt) override;
  bool finish_sweep(const std::string& sweep_id, const std::string& status,
                    const std::string& finished_at, const std::optional<std::string>& result,
                    const std::optional<std::string>& error) override;
  bool cancel_sweep(const std::string& sweep_id, const std::string& finished_at) override;
  bool remove_sweep(const std::string& sweep_id) override;
  std::vector<PointRecord> points(const std::string& sweep_id, std::int64_t from = 0,
                                  std::int64_t limit = INT64_MAX) override;
  std::map<std::string, std::int64_t> point_counts(const std::string& sweep_id) override;
  std::vector<std::string> recover_sweeps() override;
  bool healthy() override;

 private:
  void migrate();
  // The bodies of insert() and finish(), under mutex_, one transaction each.
  std::optional<JobRecord> insert_locked(const std::string& id,
                                         const std::optional<std::string>& name,
                                         const std::string& spec,
                                         const std::optional<std::string>& idempotency_key,
                                         const std::string& created_at,
                                         const std::optional<std::string>& shape,
                                         std::int64_t queue_limit);
  bool finish_locked(const std::string& id, const JobOutcome& outcome);
  // The bodies of claim_points() and finish_points(), under mutex_: one statement each, so
  // that alone it is its own transaction, and inside finish_and_claim_points()'s one part.
  std::vector<PointRecord> claim_points_locked(const std::string& sweep_id,
                                               const std::optional<std::string>& started_at,
                                               int limit);
  std::size_t finish_points_locked(const std::string& sweep_id,
                                   const std::vector<PointResult>& results);
  // A lease deadline now + lease_, in ms since the Unix epoch (this process's clock: one
  // process owns the file).
  [[nodiscard]] std::int64_t lease_deadline() const;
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
  const std::chrono::milliseconds lease_;
  // Changed under mutex_, after the transaction that changed the traces committed.
  std::atomic<std::int64_t> retained_bytes_{0};
  std::atomic<std::int64_t> evicted_count_{0};
  // Last: stops its thread before the connections close.
  WalCheckpointer checkpointer_;
};

}  // namespace smcsim::server
