#pragma once
// The HTTP server's connection threads: a pool that hands each connection to the thread that
// went idle last, and starts a thread only when every started one is busy.
#include <condition_variable>
#include <cstddef>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

namespace smcsim::server {

/// A pool of at most `max_threads` threads, started on demand, that runs each task on the
/// most recently idle thread (last in, first out).
///
/// The pool is sized for the long polls and event streams it may hold (--max-waiters,
/// --max-event-streams: 136 threads by default), while a handful of requests at a time is the
/// usual load. A pool whose idle threads share one condition variable wakes them in turn, so
/// that a few concurrent trace downloads run on ever new threads and each of them keeps its
/// own allocator caches: measured, 16 downloads grew the RSS by 69.6 MiB on 8 + 128 threads
/// against the bound of 64. Handing work to the warmest thread keeps the others cold, and a
/// thread that is never needed is never started.
class LifoPool {
 public:
  explicit LifoPool(std::size_t max_threads);
  ~LifoPool();
  LifoPool(const LifoPool&) = delete;
  LifoPool& operator=(const LifoPool&) = delete;

  /// Runs `task` on an idle thread, a new one, or, with `max_threads` busy, on the first thread
  /// that finishes (tasks waiting are run first in, first out). A task must not throw; one that
  /// does is logged and dropped.
  void enqueue(std::function<void()> task);

  /// Runs the tasks still waiting, then joins every thread. Idempotent.
  void shutdown();

  /// Threads started so far (never more than max_threads).
  [[nodiscard]] std::size_t threads() const;
  /// Threads waiting for a task.
  [[nodiscard]] std::size_t idle_threads() const;

 private:
  struct Worker {
    std::condition_variable wake;
    std::function<void()> task;  // handed over by enqueue() while the worker is idle
    std::thread thread;
  };
  void run(Worker& worker);

  const std::size_t max_threads_;
  mutable std::mutex mutex_;
  std::vector<std::unique_ptr<Worker>> workers_;
  std::vector<Worker*> idle_;  // the most recently idle last
  std::deque<std::function<void()>> waiting_;
  bool stopping_ = false;
  bool joined_ = false;
};

}  // namespace smcsim::server
