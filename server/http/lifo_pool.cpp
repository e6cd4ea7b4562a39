#include "http/lifo_pool.hpp"

#include <algorithm>
#include <cassert>
#include <exception>
#include <string>
#include <system_error>

#include "log.hpp"

namespace smcsim::server {

LifoPool::LifoPool(std::size_t max_threads) : max_threads_(std::max<std::size_t>(1, max_threads)) {}

LifoPool::~LifoPool() {
  shutdown();
}

void LifoPool::enqueue(std::function<void()> task) {
  std::lock_guard lock(mutex_);
  assert(!stopping_ && "httplib stops accepting before it shuts its task queue down");
  if (!idle_.empty()) {
    Worker* worker = idle_.back();
    idle_.pop_back();
    worker->task = std::move(task);
    worker->wake.notify_one();
    return;
  }
  if (workers_.size() < max_threads_) {
    auto worker = std::make_unique<Worker>();
    worker->task = std::move(task);
    Worker& w = *worker;
    try {
      // The new thread blocks on mutex_ until this returns.
      w.thread = std::thread([this, &w] { run(w); });
      workers_.push_back(std::move(worker));
      return;
    } catch (const std::system_error& e) {
      // Out of threads (ulimit -u, memory): the connection waits for a running thread instead.
      if (workers_.empty()) throw;
      log_line(std::string("cannot start an HTTP thread (") + e.what() + "); " +
               std::to_string(workers_.size()) + " serve");
      task = std::move(w.task);
    }
  }
  waiting_.push_back(std::move(task));
}

void LifoPool::run(Worker& worker) {
  std::unique_lock lock(mutex_);
  for (;;) {
    if (!worker.task && !waiting_.empty()) {
      worker.task = std::move(waiting_.front());
      waiting_.pop_front();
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
  }
}

void LifoPool::shutdown() {
  {
    std::lock_guard lock(mutex_);
    if (joined_) return;
    stopping_ = true;
    for (const auto& w : workers_) w->wake.notify_one();
  }
  // No enqueue() after stopping_, so workers_ no longer changes.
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

}  // namespace smcsim::server
