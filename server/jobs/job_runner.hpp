#pragma once
// The worker pool: exactly `workers` threads run simulations; HTTP threads only enqueue.

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "jobs/desired_cache.hpp"
#include "store/job_store.hpp"

namespace smcsim::server {

class Metrics;
class BoundsCache;
struct SweepSpec;

class JobRunner {
 public:
  /// Re-queues what a previous process left queued or running, then starts the threads.
  JobRunner(JobStore& store, Metrics& metrics, BoundsCache& bounds, int workers);
  ~JobRunner();  ///< stop(std::chrono::seconds(0))
  JobRunner(const JobRunner&) = delete;
  JobRunner& operator=(const JobRunner&) = delete;

  /// A place in the queue, held from the --queue-limit check until submit(), so that
  /// concurrent POSTs cannot pass the limit together. Given back when dropped unused.
  class QueueSlot {
   public:
    QueueSlot(QueueSlot&& other) noexcept : runner_(std::exchange(other.runner_, nullptr)) {}
    QueueSlot& operator=(QueueSlot&&) = delete;
    QueueSlot(const QueueSlot&) = delete;
    QueueSlot& operator=(const QueueSlot&) = delete;
    ~QueueSlot();

   private:
    friend class JobRunner;
    explicit QueueSlot(JobRunner& runner) : runner_(&runner) {}
    JobRunner* runner_;
  };
  /// A slot while fewer than `limit` jobs are queued or held; nullopt when the queue is full.
  [[nodiscard]] std::optional<QueueSlot> reserve(std::size_t limit);
  /// Adds a stored, queued job to the back of the queue, in the place `slot` held.
  void submit(const std::string& id, QueueSlot slot);

  enum class CancelResult { kCanceledQueued, kStopping, kNotActive };
  /// A queued job is canceled at once; a running one is asked to stop (within 100 ms).
  CancelResult cancel(const std::string& id);

  /// Adds a stored, active sweep. Its points run on the same threads, interleaved with single
  /// jobs: while both wait, the workers alternate between the job queue and the sweeps (and
  /// round-robin between sweeps), so a big sweep delays a single job by at most one point.
  void submit_sweep(const std::string& id);
  /// Queued points are canceled at once; running ones are asked to stop (kStopping).
  CancelResult cancel_sweep(const std::string& id);

  /// Fraction done of a running job.
  std::optional<double> progress(const std::string& id) const;

  [[nodiscard]] std::size_t queue_depth() const;
  [[nodiscard]] bool workers_alive() const;

  /// Stops taking jobs; waits up to `grace` for running ones to finish, then stops them and
  /// puts them back to queued in the store; joins the threads. Idempotent.
  void stop(std::chrono::milliseconds grace);

 private:
  struct Running {
    std::atomic<bool> cancel{false};
    std::atomic<bool> requeue{false};
    std::atomic<double> progress{0.0};
  };
  struct ActiveSweep {
    std::string id;
    std::shared_ptr<const SweepSpec> spec;
    int in_flight = 0;       ///< points running now
    bool exhausted = false;  ///< no point left to start
    std::map<std::int64_t, std::shared_ptr<Running>> running;
  };
  struct PointTask {
    std::shared_ptr<ActiveSweep> sweep;
    PointRecord point;
    std::shared_ptr<Running> running;
  };
  void work();
  void run(const std::string& id, Running& running);
  // Under mutex_: the next point of the sweep at the front of ready_sweeps_, or nullopt
  // (the sweep may have finished).
  std::optional<PointTask> next_point();
  void run_point(const PointTask& task);
  // Under mutex_: a sweep with nothing left to start or running is finished in the store.
  void finish_sweep_if_done(const std::shared_ptr<ActiveSweep>& sweep);
  void finish_search(ActiveSweep& sweep);
  [[nodiscard]] bool idle() const;  // under mutex_

  JobStore& store_;
  Metrics& metrics_;
  BoundsCache& bounds_;
  DesiredCache desired_;  ///< the desired path a sweep's points share
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  std::condition_variable idle_;
  std::deque<std::string> queue_;
  std::size_t reserved_ = 0;  // QueueSlots held, not yet submitted
  std::map<std::string, std::shared_ptr<Running>> running_;
  std::map<std::string, std::shared_ptr<ActiveSweep>> sweeps_;
  std::deque<std::string> ready_sweeps_;  ///< sweeps that can start a point, round-robin
  bool sweep_turn_ = false;               ///< the next pick prefers a sweep point
  int points_in_flight_ = 0;
  bool stopping_ = false;
  std::atomic<int> alive_{0};
  std::vector<std::thread> threads_;
};

}  // namespace smcsim::server
