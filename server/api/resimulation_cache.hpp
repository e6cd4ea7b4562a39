#pragma once
// Traces simulated again to answer a request (a sweep point's trace, plots and animation), the
// last ones kept within a byte budget, each simulated once however many requests ask for it at
// the same moment, and at most a few simulated at once: a client repeating GETs of a point costs
// one simulation, and many clients cannot take every core from /healthz.

#include <cstddef>
#include <functional>
#include <future>
#include <list>
#include <memory>
#include <mutex>
#include <string>
#include <unordered_map>

#include "smcsim/trace.hpp"

namespace smcsim::server {

class ResimulationCache {
 public:
  /// Kept traces up to `max_bytes` in all (the least recently used go first); at most
  /// `max_running` simulations under way at once.
  ResimulationCache(std::size_t max_bytes, std::size_t max_running);

  /// The trace under `key`: the kept one, the one another request is simulating (waited for), or
  /// `simulate()`'s, run here and kept (unless it alone exceeds max_bytes). Throws ApiError 503
  /// with Retry-After when max_running simulations for other keys are under way, or
  /// kMaxWaiting requests already wait for ones under way (each wait holds an HTTP thread);
  /// rethrows what `simulate` threw (nothing kept).
  std::shared_ptr<const Trace> get(const std::string& key, const std::function<Trace()>& simulate);

  /// Simulations run so far (each a miss: the rest were answered from the cache or a wait).
  [[nodiscard]] std::size_t simulations() const;
  [[nodiscard]] std::size_t bytes() const;
  /// Requests waiting now for a simulation another request runs.
  [[nodiscard]] std::size_t waiting() const;

  static constexpr std::size_t kDefaultBytes = std::size_t{64} << 20;
  static constexpr std::size_t kDefaultRunning = 2;
  static constexpr std::size_t kMaxWaiting = 4;

 private:
  struct Entry {
    std::shared_future<std::shared_ptr<const Trace>> trace;
    std::size_t bytes = 0;  // 0 while simulating
    std::list<std::string>::iterator lru;
  };
  void evict_locked();

  const std::size_t max_bytes_;
  const std::size_t max_running_;
  mutable std::mutex mutex_;
  std::unordered_map<std::string, Entry> entries_;
  std::list<std::string> lru_;  // most recently used first; finished entries only
  std::size_t bytes_ = 0;
  std::size_t running_ = 0;
  std::size_t waiting_ = 0;
  std::size_t simulations_ = 0;
};

}  // namespace smcsim::server
