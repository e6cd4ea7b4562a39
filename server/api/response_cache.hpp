#pragma once
// Rendered bodies of immutable results (traces, plots, reports of finished jobs), by ETag.

#include <cstddef>
#include <list>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include "api/http_types.hpp"

namespace smcsim::server {

/// A least-recently-used cache bounded in bytes of body. Thread-safe. The ETag already names
/// the job, its finish time and the exact request, so an entry never goes stale; a deleted
/// job is refused (404) before the cache is asked.
class ResponseCache {
 public:
  explicit ResponseCache(std::size_t max_bytes) : max_bytes_(max_bytes) {}

  /// Default budget: a few hundred dashboards or ~50 full JSON traces.
  static constexpr std::size_t kDefaultBytes = 64u * 1024u * 1024u;

  [[nodiscard]] std::shared_ptr<const Response> get(const std::string& etag);
  /// Stores `response` unless its body alone exceeds a quarter of the budget.
  void put(const std::string& etag, Response response);

  [[nodiscard]] std::size_t bytes() const;

 private:
  struct Entry {
    std::string etag;
    std::shared_ptr<const Response> response;
  };
  mutable std::mutex mutex_;
  std::size_t max_bytes_;
  std::size_t bytes_ = 0;
  std::list<Entry> lru_;  // most recent first
  std::map<std::string, std::list<Entry>::iterator> index_;
};

}  // namespace smcsim::server
