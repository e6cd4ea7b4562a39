#pragma once
// Counters and histograms behind GET /metrics (Prometheus text exposition format 0.0.4).

#include <array>
#include <cstdint>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <tuple>

namespace smcsim::server {

/// The store's traces at scrape time (Store::retained_trace_bytes, traces_evicted).
struct TraceGauges {
  std::int64_t bytes = 0;          ///< held in full (not evicted), bytes as stored
  std::int64_t evicted_total = 0;  ///< traces evicted by this process
  std::optional<std::int64_t> retention_bytes;  ///< --trace-retention, bytes; nullopt: off
};

/// The requests that wait at scrape time (api/live.hpp) and their bounds.
struct LiveGauges {
  std::size_t waiting = 0;          ///< in GET ...?wait=
  std::size_t waiting_limit = 0;    ///< --max-waiters
  std::size_t streams = 0;          ///< open GET .../events streams
  std::size_t streams_limit = 0;    ///< --max-event-streams
};

class Metrics {
 public:
  /// Upper bounds (s) of the job run time histogram buckets; +Inf is implicit.
  static constexpr std::array<double, 12> kJobSecondsBuckets = {
      0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0, 60.0};

  void observe_http(const std::string& method, const std::string& route, int status);
  void observe_job(const std::string& status, double seconds);
  void observe_point(const std::string& status);
  /// A result the store refused, its claim no longer current (fencing); `kind`: job or point.
  void observe_refused(const std::string& kind);
  /// An evicted trace simulated again to answer a request; `identical`: its checksum is the
  /// stored one.
  void observe_resimulation(bool identical);

  /// The exposition text; `jobs_by_status`, `queue_depth`, `traces` and `live` are read by the
  /// caller at scrape time from the store, the runner and the HTTP services.
  std::string render(const std::map<std::string, std::int64_t>& jobs_by_status,
                     std::size_t queue_depth, const TraceGauges& traces = {},
                     const LiveGauges& live = {}) const;

 private:
  mutable std::mutex mutex_;
  std::map<std::tuple<std::string, std::string, int>, std::uint64_t> http_requests_;
  std::map<std::string, std::uint64_t> jobs_finished_;
  std::map<std::string, std::uint64_t> points_finished_;
  std::map<std::string, std::uint64_t> refused_{{"job", 0}, {"point", 0}};
  std::uint64_t resimulated_identical_ = 0;
  std::uint64_t resimulated_differing_ = 0;
  std::array<std::uint64_t, kJobSecondsBuckets.size()> job_seconds_buckets_{};
  std::uint64_t job_seconds_count_ = 0;
  double job_seconds_sum_ = 0.0;
};

}  // namespace smcsim::server
