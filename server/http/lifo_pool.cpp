#include "http/lifo_pool.hpp"

#include <algorithm>
#include <cassert>
#include <exception>
#include <string>
#include <system_error>

#include "log.hpp"

namespace smcsim::server {
thread_local LifoPool* LifoPool::current_pool_ = nullptr;
thread_local LifoPool::Worker* LifoPool::current_worker_ = nullptr;

LifoPool::LifoPool(std::size_t max_active, std::size_t max_threads)
    : max_active_(std::max<std::size_t>(1, max_active)),
      max_threads_(std::max(max_active_, max_threads)) {}

LifoPool::~LifoPool() {
  shutdown();
}

void LifoPool::enqueue(std::function<void()> task) {
  std::lock_guard lock(mutex_);
  assert(!stopping_ && "httplib stops accepting before it shuts its task queue down");
  queued_.push_back(std::move(task));
  dispatch_locked();
}

void LifoPool::dispatch_locked() {
  while (!queued_.empty() && active_ < max_active_) {
    if (!idle_.empty()) {
      Worker* worker = idle_.back();
      idle_.pop_back();
      take_queued_locked(*worker);
      worker->wake.notify_one();
      continue;
    }
    if (workers_.size() == max_threads_) return;  // the first thread to finish takes it
    auto worker = std::make_unique<Worker>();
    Worker& w = *worker;
    try {
      // The new thread blocks on mutex_ until the caller lets it go.
      w.thread = std::thread([this, &w] { run(w); });
    } catch (const std::system_error& e) {
      // Out of threads (ulimit -u, memory): the task waits for a running thread instead.
      log_line(std::string("cannot start an HTTP thread (") + e.what() + "); " +
               std::to_string(workers_.size()) + " serve");
      if (workers_.empty()) throw;
      return;
    }
    take_queued_locked(w);
    workers_.push_back(std::move(worker));
  }
}

void LifoPool::take_queued_locked(Worker& worker) {
  worker.task = std::move(queued_.front());
  queued_.pop_front();
  ++active_;
  worker.counted = true;
}

void LifoPool::run(Worker& worker) {
  current_pool_ = this;
  current_worker_ = &worker;
  std::unique_lock lock(mutex_);
  for (;;) {
    if (!worker.task && !queued_.empty() && (active_ < max_active_ || stopping_)) {
      take_queued_locked(worker);
    }
    if (!worker.task) {
      if (stopping_) return;
      idle_.push_back(&worker);
      worker.wake.wait(lock, [&] { return worker.task != nullptr || stopping_; });
      if (!worker.task) idle_.erase(std::find(idle_.begin(), idle_.end(), &worker));
      continue;
    }
    std::function<void()> task = std::move(worker.task);
    worker.task = nullptr;
    lock.unlock();
    try {
      task();
    } catch (const std::exception& e) {
      log_line(std::string("an HTTP connection's task threw: ") + e.what());
    } catch (...) {
      log_line("an HTTP connection's task threw a non-exception");
    }
    task = nullptr;  // what it captured goes before the lock is taken again
    lock.lock();
    if (worker.counted) --active_;
    worker.counted = false;
  }
}

void LifoPool::shutdown() {
  {
    std::lock_guard lock(mutex_);
    if (joined_) return;
    stopping_ = true;
    for (const auto& w : workers_) w->wake.notify_one();
  }
  // No enqueue() after stopping_, and a Waiting scope starts no thread once stopping_ is set:
  // workers_ no longer changes.
  for (const auto& w : workers_) {
    if (w->thread.joinable()) w->thread.join();
  }
  std::lock_guard lock(mutex_);
  joined_ = true;
}

std::size_t LifoPool::threads() const {
  std::lock_guard lock(mutex_);
  return workers_.size();
}

std::size_t LifoPool::idle_threads() const {
  std::lock_guard lock(mutex_);
  return idle_.size();
}

std::size_t LifoPool::active() const {
  std::lock_guard lock(mutex_);
  return active_;
}

bool LifoPool::uncount() {
  LifoPool* pool = current_pool_;
  if (!pool) return false;
  Worker& worker = *current_worker_;
  std::lock_guard lock(pool->mutex_);
  if (!worker.counted) return false;
  worker.counted = false;
  assert(pool->active_ > 0);
  --pool->active_;
  if (!pool->stopping_) pool->dispatch_locked();
  return true;
}

void LifoPool::recount() {
  LifoPool* pool = current_pool_;
  if (!pool) return;
  Worker& worker = *current_worker_;
  std::lock_guard lock(pool->mutex_);
  if (worker.counted) return;
  worker.counted = true;
  ++pool->active_;
}

void LifoPool::idle() {
  uncount();
}

void LifoPool::resumed() {
  recount();
}

LifoPool::Waiting::Waiting() : counted_(uncount()) {}

LifoPool::Waiting::~Waiting() {
  if (counted_) recount();
}

}  // namespace smcsim::server
