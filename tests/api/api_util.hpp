#pragma once
// Job-level helpers for API tests over the harness.
#include <nlohmann/json.hpp>

#include <fstream>
#include <set>
#include <string>

#include "harness.hpp"

namespace smcsim::testing {

/// About 50 ms of work even under sanitizers: 500 control periods.
inline const char* const kQuickJob =
    R"({"name": "quick", "trajectory": {"period": 0.5}, "simulation": {"duration": 0.5}})";

/// testing::diverging_scenario() (tests/common/scenarios.hpp) as a job: computed torque with
/// gains far too high for Ts = 10 ms, which diverges within its 5 s.
inline const char* const kDivergingJob = R"({"name": "diverges",
    "controller": {"type": "computed_torque", "kp": [1e6, 1e6], "kd": [1e4, 1e4]},
    "simulation": {"control_period": 0.01}})";

/// Hours of work: 2e6 control periods x 100 RK4 substeps. Tests cancel it.
inline const char* const kLongJob =
    R"({"name": "long", "simulation": {"duration": 2000, "substeps": 100, "record_every": 1000}})";

/// Resident memory of a process, KiB (VmRSS), or -1.
inline long rss_kib(pid_t pid) {
  std::ifstream status("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(status, line)) {
    if (line.rfind("VmRSS:", 0) == 0) return std::stol(line.substr(6));
  }
  return -1;
}

inline nlohmann::json body_json(const HttpResponse& r) {
  return nlohmann::json::parse(r.body, nullptr, /*allow_exceptions=*/false);
}

inline HttpResponse post_job(int port, const std::string& body,
                             std::map<std::string, std::string> headers = {}) {
  return http(port, "POST", "/v1/jobs", body, headers);
}

/// Posts and returns the new job's id (fails the test on anything but 202).
inline std::string submit(int port, const std::string& body) {
  const HttpResponse r = post_job(port, body);
  EXPECT_EQ(r.status, 202) << r.body;
  return body_json(r).value("id", "");
}

inline nlohmann::json get_job(int port, const std::string& id) {
  return body_json(http(port, "GET", "/v1/jobs/" + id));
}

/// Polls the job until its status is one of `statuses` (default: any final one).
inline nlohmann::json wait_for(int port, const std::string& id,
                               std::set<std::string> statuses = {"succeeded", "failed", "canceled"},
                               std::chrono::milliseconds deadline = std::chrono::seconds(120)) {
  nlohmann::json job;
  wait_until(
      [&] {
        job = get_job(port, id);
        return job.is_object() && statuses.count(job.value("status", ""));
      },
      deadline);
  return job;
}

/// GET /v1/sweeps/{id} (with `query`, e.g. "?best=rms_ee_error").
inline nlohmann::json get_sweep(int port, const std::string& id, const std::string& query = "") {
  return body_json(http(port, "GET", "/v1/sweeps/" + id + query));
}

/// Posts a sweep and returns its id (fails the test on anything but 202 with its Location).
inline std::string submit_sweep(int port, const std::string& body,
                                std::map<std::string, std::string> headers = {}) {
  const HttpResponse r = http(port, "POST", "/v1/sweeps", body, headers);
  EXPECT_EQ(r.status, 202) << r.body;
  EXPECT_EQ(r.header("location"), "/v1/sweeps/" + body_json(r).value("id", ""));
  return body_json(r).value("id", "");
}

/// Polls the sweep until it has finished (succeeded, failed or canceled).
inline nlohmann::json wait_for_sweep(
    int port, const std::string& id,
    std::chrono::milliseconds deadline = std::chrono::seconds(180)) {
  nlohmann::json sweep;
  wait_until(
      [&] {
        sweep = get_sweep(port, id);
        const std::string status = sweep.value("status", "");
        return status == "succeeded" || status == "failed" || status == "canceled";
      },
      deadline);
  return sweep;
}

}  // namespace smcsim::testing
