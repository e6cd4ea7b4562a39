#include "metrics.hpp"

#include <charconv>

namespace smcsim::server {
namespace {

std::string number(double v) {
  char buffer[32];
  const auto [end, ec] = std::to_chars(buffer, buffer + sizeof buffer, v);
  return std::string(buffer, end);
}

// Label values come from our own route table and status words; escape anyway per the format.
std::string label(const std::string& value) {
  std::string out;
  for (const char c : value) {
    if (c == '\\' || c == '"') out += '\\';
    if (c == '\n') {
      out += "\\n";
      continue;
    }
    out += c;
  }
  return out;
}

}  // namespace

void Metrics::observe_http(const std::string& method, const std::string& route, int status) {
  std::lock_guard lock(mutex_);
  ++http_requests_[{method, route, status}];
}

void Metrics::observe_job(const std::string& status, double seconds) {
  std::lock_guard lock(mutex_);
  ++jobs_finished_[status];
  for (std::size_t i = 0; i < kJobSecondsBuckets.size(); ++i) {
    if (seconds <= kJobSecondsBuckets[i]) ++job_seconds_buckets_[i];
  }
  ++job_seconds_count_;
  job_seconds_sum_ += seconds;
}

void Metrics::observe_point(const std::string& status) {
  std::lock_guard lock(mutex_);
  ++points_finished_[status];
}

void Metrics::observe_refused(const std::string& kind) {
  std::lock_guard lock(mutex_);
  ++refused_[kind];
}

void Metrics::observe_resimulation(bool identical) {
  std::lock_guard lock(mutex_);
  ++(identical ? resimulated_identical_ : resimulated_differing_);
}

std::string Metrics::render(const std::map<std::string, std::int64_t>& jobs_by_status,
                            std::size_t queue_depth, const TraceGauges& traces,
                            const LiveGauges& live) const {
  std::lock_guard lock(mutex_);
  std::string out;
  out += "# HELP smcsim_jobs Jobs in the store by status.\n# TYPE smcsim_jobs gauge\n";
  for (const auto& [status, n] : jobs_by_status) {
    out += "smcsim_jobs{status=\"" + label(status) + "\"} " + std::to_string(n) + "\n";
  }
  out += "# HELP smcsim_queue_depth Jobs waiting for a worker (in the database: on every node).\n# TYPE smcsim_queue_depth gauge\n";
  out += "smcsim_queue_depth " + std::to_string(queue_depth) + "\n";
  out +=
      "# HELP smcsim_waiting_requests GET requests waiting in ?wait= for a job or sweep to "
      "finish.\n# TYPE smcsim_waiting_requests gauge\n"
      "smcsim_waiting_requests " + std::to_string(live.waiting) + "\n"
      "# HELP smcsim_waiting_requests_limit --max-waiters.\n"
      "# TYPE smcsim_waiting_requests_limit gauge\n"
      "smcsim_waiting_requests_limit " + std::to_string(live.waiting_limit) + "\n"
      "# HELP smcsim_event_streams Open Server-Sent Event streams (GET .../events).\n"
      "# TYPE smcsim_event_streams gauge\n"
      "smcsim_event_streams " + std::to_string(live.streams) + "\n"
      "# HELP smcsim_event_streams_limit --max-event-streams.\n"
      "# TYPE smcsim_event_streams_limit gauge\n"
      "smcsim_event_streams_limit " + std::to_string(live.streams_limit) + "\n";
  out +=
      "# HELP smcsim_jobs_finished_total Runs finished by this process, by final status.\n"
      "# TYPE smcsim_jobs_finished_total counter\n";
  for (const auto& [status, n] : jobs_finished_) {
    out +=
        "smcsim_jobs_finished_total{status=\"" + label(status) + "\"} " + std::to_string(n) + "\n";
  }
  out +=
      "# HELP smcsim_sweep_points_finished_total Sweep points finished by this process, by "
      "status.\n# TYPE smcsim_sweep_points_finished_total counter\n";
  for (const auto& [status, n] : points_finished_) {
    out += "smcsim_sweep_points_finished_total{status=\"" + label(status) + "\"} " +
           std::to_string(n) + "\n";
  }
  out +=
      "# HELP smcsim_results_refused_total Results of this process the store refused because "
      "their claim was no longer current (the lease ran out and another node took the work "
      "over), by kind.\n# TYPE smcsim_results_refused_total counter\n";
  for (const auto& [kind, n] : refused_) {
    out += "smcsim_results_refused_total{kind=\"" + label(kind) + "\"} " + std::to_string(n) +
           "\n";
  }
  out +=
      "# HELP smcsim_trace_bytes Bytes of the stored traces held in full (not evicted).\n"
      "# TYPE smcsim_trace_bytes gauge\n"
      "smcsim_trace_bytes " +
      std::to_string(traces.bytes) + "\n";
  if (traces.retention_bytes) {
    out +=
        "# HELP smcsim_trace_retention_bytes The --trace-retention cap on smcsim_trace_bytes.\n"
        "# TYPE smcsim_trace_retention_bytes gauge\n"
        "smcsim_trace_retention_bytes " +
        std::to_string(*traces.retention_bytes) + "\n";
  }
  out +=
      "# HELP smcsim_traces_evicted_total Traces evicted by this process (--trace-retention).\n"
      "# TYPE smcsim_traces_evicted_total counter\n"
      "smcsim_traces_evicted_total " +
      std::to_string(traces.evicted_total) + "\n";
  out +=
      "# HELP smcsim_traces_resimulated_total Evicted traces simulated again to answer a "
      "request, by whether the checksum matched the stored one.\n"
      "# TYPE smcsim_traces_resimulated_total counter\n"
      "smcsim_traces_resimulated_total{result=\"identical\"} " +
      std::to_string(resimulated_identical_) +
      "\nsmcsim_traces_resimulated_total{result=\"differs\"} " +
      std::to_string(resimulated_differing_) + "\n";
  out +=
      "# HELP smcsim_job_run_seconds Wall time of one run on a worker.\n"
      "# TYPE smcsim_job_run_seconds histogram\n";
  for (std::size_t i = 0; i < kJobSecondsBuckets.size(); ++i) {
    out += "smcsim_job_run_seconds_bucket{le=\"" + number(kJobSecondsBuckets[i]) + "\"} " +
           std::to_string(job_seconds_buckets_[i]) + "\n";
  }
  out += "smcsim_job_run_seconds_bucket{le=\"+Inf\"} " + std::to_string(job_seconds_count_) + "\n";
  out += "smcsim_job_run_seconds_sum " + number(job_seconds_sum_) + "\n";
  out += "smcsim_job_run_seconds_count " + std::to_string(job_seconds_count_) + "\n";
  out +=
      "# HELP smcsim_http_requests_total HTTP requests by method, route and status code.\n"
      "# TYPE smcsim_http_requests_total counter\n";
  for (const auto& [key, n] : http_requests_) {
    const auto& [method, route, status] = key;
    out += "smcsim_http_requests_total{method=\"" + label(method) + "\",route=\"" + label(route) +
           "\",code=\"" + std::to_string(status) + "\"} " + std::to_string(n) + "\n";
  }
  return out;
}

}  // namespace smcsim::server
