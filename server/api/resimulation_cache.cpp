// ResimulationCache: single-flight simulation of a key, an LRU of finished traces by bytes.
#include "api/resimulation_cache.hpp"

#include <algorithm>

#include "api/problem.hpp"

namespace smcsim::server {
namespace {

std::size_t bytes_of(const Trace& trace) {
  return trace.capacity() * trace.channel_count() * sizeof(double);
}

}  // namespace

ResimulationCache::ResimulationCache(std::size_t max_bytes, std::size_t max_running)
    : max_bytes_(max_bytes), max_running_(max_running) {}

std::shared_ptr<const Trace> ResimulationCache::get(const std::string& key,
                                                    const std::function<Trace()>& simulate) {
  std::unique_lock lock(mutex_);
  if (const auto it = entries_.find(key); it != entries_.end()) {
    Entry& e = it->second;
    std::shared_future<std::shared_ptr<const Trace>> trace = e.trace;
    if (e.bytes > 0) {
      lru_.splice(lru_.begin(), lru_, e.lru);
      return trace.get();  // kept: ready
    }
    if (waiting_ >= kMaxWaiting) {
      throw ApiError(503, "",
                     std::to_string(waiting_) +
                         " requests already wait for this trace to be simulated again; retry "
                         "shortly")
          .with_header("Retry-After", "1");
    }
    ++waiting_;
    lock.unlock();
    // Waits for the request simulating it; rethrows its failure.
    struct Leave {
      ResimulationCache& cache;
      ~Leave() {
        std::lock_guard guard(cache.mutex_);
        --cache.waiting_;
      }
    } leave{*this};
    return trace.get();
  }
  if (running_ >= max_running_) {
    throw ApiError(503, "",
                   std::to_string(running_) +
                       " traces are being simulated again for other requests; retry shortly")
        .with_header("Retry-After", "1");
  }
  std::promise<std::shared_ptr<const Trace>> promise;
  entries_[key].trace = promise.get_future().share();
  ++running_;
  ++simulations_;
  lock.unlock();
  std::shared_ptr<const Trace> trace;
  try {
    trace = std::make_shared<const Trace>(simulate());
  } catch (...) {
    lock.lock();
    --running_;
    entries_.erase(key);
    lock.unlock();
    promise.set_exception(std::current_exception());
    throw;
  }
  promise.set_value(trace);
  lock.lock();
  --running_;
  const std::size_t bytes = std::max<std::size_t>(1, bytes_of(*trace));
  if (bytes > max_bytes_) {
    // Larger than the whole budget: answered, not kept (its waiters hold it meanwhile).
    entries_.erase(key);
    return trace;
  }
  Entry& e = entries_[key];
  e.bytes = bytes;
  lru_.push_front(key);
  e.lru = lru_.begin();
  bytes_ += e.bytes;
  evict_locked();
  return trace;
}

void ResimulationCache::evict_locked() {
  while (bytes_ > max_bytes_ && !lru_.empty()) {
    const auto it = entries_.find(lru_.back());
    bytes_ -= it->second.bytes;
    entries_.erase(it);
    lru_.pop_back();
  }
}

std::size_t ResimulationCache::simulations() const {
  std::lock_guard lock(mutex_);
  return simulations_;
}

std::size_t ResimulationCache::waiting() const {
  std::lock_guard lock(mutex_);
  return waiting_;
}

std::size_t ResimulationCache::bytes() const {
  std::lock_guard lock(mutex_);
  return bytes_;
}

}  // namespace smcsim::server
