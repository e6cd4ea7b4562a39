#pragma once
// The HTTP server's connection threads: at most a few connections served at a time, each by
// the thread that went idle last, and more threads only for connections that wait.
#include <condition_variable>
#include <cstddef>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

namespace smcsim::server {

/// A pool that runs at most `max_active` tasks at a time, on at most `max_threads` threads
/// started on demand, each task on the thread that went idle last (last in, first out). A
/// task that blocks on something other than its own work (a long poll, an event stream between
/// events) says so with a `Waiting` scope: while it waits it does not count against
/// `max_active`, and the pool runs a queued task on another thread in its place (the way
/// Java's ForkJoinPool compensates a managed blocker).
///
/// For httplib a task is a connection, `max_active` its default pool of 8 and `max_threads`
/// that plus --max-waiters and --max-event-streams; a connection kept alive between requests
/// is idle() and does not count either (8 idle keep-alive clients would otherwise hold every
/// place for httplib's keep-alive timeout of 5 s). Measured with 16 concurrent downloads of a
/// 1e6-sample trace: on httplib's ThreadPool of 136 threads, where 16 connections ran on 16
/// threads (8 of them waiting for a permit), the RSS grew by 70 MiB against the bound of 64,
/// since every thread that has served a download keeps its own allocator caches; queued
/// connections on warm threads keep it where 8 threads had it.
class LifoPool {
 public:
  LifoPool(std::size_t max_active, std::size_t max_threads);
  ~LifoPool();
  LifoPool(const LifoPool&) = delete;
  LifoPool& operator=(const LifoPool&) = delete;

  /// Runs `task` on an idle thread or a new one, or, with `max_active` tasks running, after
  /// the tasks queued before it (first in, first out). A task must not throw; one that does is
  /// logged and dropped.
  void enqueue(std::function<void()> task);

  /// Runs the queued tasks (without the bound of max_active), then joins every thread.
  /// Idempotent.
  void shutdown();

  [[nodiscard]] std::size_t threads() const;       ///< threads started so far
  [[nodiscard]] std::size_t idle_threads() const;  ///< threads waiting for a task
  [[nodiscard]] std::size_t active() const;        ///< tasks running, less those in Waiting

  /// While alive, the task on this thread waits and does not count as active. Outside a pool
  /// thread (a handler called by a test), or in a task that is idle(), it does nothing. On its
  /// end the task counts again, even above max_active: it finishes what it has.
  class Waiting {
   public:
    Waiting();
    ~Waiting();
    Waiting(const Waiting&) = delete;
    Waiting& operator=(const Waiting&) = delete;

   private:
    bool counted_ = false;  // this scope took the task out of the count
  };

  /// The task on this thread has done its work and waits for more, for as long as it likes:
  /// for httplib, a keep-alive connection whose answer has been sent, until its next request.
  /// It no longer counts as active. No-op off a pool thread or when already idle.
  static void idle();
  /// The task on this thread works again (a request arrived on its connection): it counts as
  /// active, even above max_active. No-op off a pool thread or when not idle.
  static void resumed();

 private:
  struct Worker {
    std::condition_variable wake;
    std::function<void()> task;  // handed over while the worker is idle
    std::thread thread;
    bool counted = false;  // its task counts in active_ (not idle(), not in a Waiting scope)
  };
  // Takes this thread's task out of active_ (false when it was not in) or puts it back.
  static bool uncount();
  static void recount();
  void run(Worker& worker);
  // Under mutex_: the first queued task becomes `worker`'s, counted as active.
  void take_queued_locked(Worker& worker);
  static thread_local LifoPool* current_pool_;  // the pool whose thread this is
  static thread_local Worker* current_worker_;  // this thread's worker
  void dispatch_locked();  // hands queued tasks to threads while max_active allows

  const std::size_t max_active_;
  const std::size_t max_threads_;
  mutable std::mutex mutex_;
  std::vector<std::unique_ptr<Worker>> workers_;
  std::vector<Worker*> idle_;  // the most recently idle last
  std::deque<std::function<void()>> queued_;
  std::size_t active_ = 0;
  bool stopping_ = false;
  bool joined_ = false;
};

}  // namespace smcsim::server
