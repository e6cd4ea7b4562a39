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
#include <vector>

#include "store/job_store.hpp"

namespace smcsim::server {

class Metrics;
class BoundsCache;

class JobRunner {
 public:
  /// Re-queues what a previous process left queued or running, then starts the threads.
  JobRunner(JobStore& store, Metrics& metrics, BoundsCache& bounds, int workers);
  ~JobRunner();  ///< stop(std::chrono::seconds(0))
  JobRunner(const JobRunner&) = delete;
  JobRunner& operator=(const JobRunner&) = delete;

  /// Adds a stored, queued job to the back of the queue.
  void submit(const std::string& id);

  enum class CancelResult { kCanceledQueued, kStopping, kNotActive };
  /// A queued job is canceled at once; a running one is asked to stop (within 100 ms).
  CancelResult cancel(const std::string& id);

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
  void work();
  void run(const std::string& id, Running& running);

  JobStore& store_;
  Metrics& metrics_;
  BoundsCache& bounds_;
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  std::condition_variable idle_;
  std::deque<std::string> queue_;
  std::map<std::string, std::shared_ptr<Running>> running_;
  bool stopping_ = false;
  std::atomic<int> alive_{0};
  std::vector<std::thread> threads_;
};

}  // namespace smcsim::server
