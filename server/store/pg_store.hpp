#pragma once
// The PostgreSQL store: jobs, sweeps and traces in one PostgreSQL database (--db
// postgresql://...), through libpq. Thread-safe: a pool of connections, one per caller at a
// time. Its SQL is in pg_store.cpp and pg_sweep_store.cpp.

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "store/pg.hpp"
#include "store/store.hpp"

namespace smcsim::server {

class PgStore final : public Store {
 public:
  /// Connects to `url` (a libpq URI or connection string) and migrates its schema to the
  /// current version, under an advisory lock so that nodes starting together migrate once.
  /// With `trace_retention_bytes` the traces held in full take at most that many bytes, as on
  /// SQLite. Claims are leased for `lease`, timed by the database's clock (now()), so the nodes'
  /// clocks need not agree. Throws StoreError when the database cannot be reached or is newer
  /// than this build.
  explicit PgStore(const std::string& url,
                   std::optional<std::int64_t> trace_retention_bytes = std::nullopt,
                   std::chrono::milliseconds lease = std::chrono::milliseconds(10'000));
  ~PgStore() override;

  /// Current version of the schema (table smcsim_schema).
  static constexpr int kSchemaVersion = 6;
  /// Connections one node opens at most: its workers', its HTTP threads' and its own.
  static constexpr int kMaxConnections = 12;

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
  void publish_progress(const std::vector<JobProgress>& running) override;
  std::int64_t reap_expired() override;
  std::int64_t count_queued() override;
  /// LISTENs on channel smcsim_work (NOTIFYed by triggers when work is queued, a sweep added
  /// or a cancel requested) and smcsim_change (a job's or sweep's id, when its status changed)
  /// on a connection and a thread of its own, reconnecting after a database restart;
  /// `on_work` (once for a batch of smcsim_work, and at every connection) and `on_change` (for
  /// each id) run on that thread.
  void subscribe(std::function<void()> on_work,
                 std::function<void(const std::string& id)> on_change) override;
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
  bool admit_sweep(const std::function<void()>& admit) override;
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
  void migrate(PgConnection& c);
  // Rows of (status, count) as a count for every status, zero where there are none.
  static std::map<std::string, std::int64_t> status_counts(const PgResult& r);
  // f(connection) on a pooled connection. A database that cannot be reached
  // (StoreError::unreachable()) is tried again with backoff, 50 ms doubling to 1 s, for about
  // 2 s, or 10 minutes on a thread that waits out outages (wait_out_outages_on_this_thread()):
  // so f must be safe to run again after a commit it did not hear of.
  template <class F>
  auto retrying(F&& f) -> decltype(f(std::declval<PgConnection&>())) {
    const auto budget = waits_out_outages() ? std::chrono::milliseconds(600'000)
                                            : std::chrono::milliseconds(2'000);
    const auto deadline = std::chrono::steady_clock::now() + budget;
    auto backoff = std::chrono::milliseconds(50);
    for (;;) {
      try {
        PgPool::Lease c = pool_.acquire();
        return f(*c);
      } catch (const StoreError& e) {
        if (!e.unreachable() || std::chrono::steady_clock::now() + backoff > deadline) throw;
      }
      std::this_thread::sleep_for(backoff);
      backoff = std::min(2 * backoff, std::chrono::milliseconds(1'000));
    }
  }
  // The bodies of claim_points() and finish_points() on one connection, in the caller's
  // transaction if any. `again`: this is a retry after a failure that may have committed
  // (the claim then looks for the points taken under `token`, the finish for its results).
  std::vector<PointRecord> claim_points_on(PgConnection& c, const std::string& sweep_id,
                                           const std::optional<std::string>& started_at,
                                           int limit, const std::string& token, bool again);
  static std::size_t finish_points_on(PgConnection& c, const std::string& sweep_id,
                                      const std::vector<PointResult>& results, bool again);
  // The listener thread's loop (subscribe()), and its call of the subscriber.
  void listen();
  void notify_subscriber(const std::vector<PgConnection::Notification>& got);
  const std::string url_;
  PgPool pool_;
  const std::optional<std::int64_t> retention_;
  const std::chrono::milliseconds lease_;
  std::atomic<bool> stopping_{false};
  std::mutex listen_mutex_;
  // One admit_sweep() of this node at a time: each holds a pooled connection while it waits
  // for the database's lock, and more waiters than the pool has connections would leave the
  // holder none to insert with.
  std::mutex admission_mutex_;
  std::function<void()> on_work_;                        // under listen_mutex_
  std::function<void(const std::string& id)> on_change_;  // under listen_mutex_
  std::thread listener_;
  std::atomic<std::int64_t> retained_bytes_{0};
  std::atomic<std::int64_t> evicted_count_{0};
};

}  // namespace smcsim::server
