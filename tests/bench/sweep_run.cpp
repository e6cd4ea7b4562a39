#include "sweep_run.hpp"

#include <malloc.h>
#include <stdlib.h>
#include <sys/resource.h>

#include <chrono>
#include <filesystem>
#include <thread>

#include "jobs/bounds_cache.hpp"
#include "jobs/job_runner.hpp"
#include "log.hpp"
#include "metrics.hpp"
#include "store/sqlite_store.hpp"

namespace smcsim::server {
namespace {

// CPU seconds of the whole process (every thread) so far.
double process_cpu_seconds() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  const auto seconds = [](const timeval& t) {
    return static_cast<double>(t.tv_sec) + 1e-6 * static_cast<double>(t.tv_usec);
  };
  return seconds(usage.ru_utime) + seconds(usage.ru_stime);
}

}  // namespace

void use_server_malloc_settings() {
  // As server/main.cpp, both: a trim threshold alone also fixes the mmap threshold at its
  // default 128 kB, and every simulation's 680 kB trace became a fresh mmap, page-faulted in.
  mallopt(M_TRIM_THRESHOLD, 128 * 1024 * 1024);
  mallopt(M_MMAP_THRESHOLD, 32 * 1024 * 1024);
}

SweepTiming time_sweep(const std::string& dir, const SweepSpec& spec,
                       const std::vector<std::string>& values) {
  std::filesystem::remove(dir + "/bench.db");
  SqliteStore store(dir + "/bench.db");
  Metrics metrics;
  BoundsCache bounds;
  SweepRecord record;
  record.id = "0123456789abcdef0123456789abcdef";
  record.mode = mode_name(spec.mode);
  record.spec = spec.request;
  record.total = spec.total_points();
  record.created_at = now_rfc3339();
  JobRunner runner(store, metrics, bounds, 2);
  store.insert_sweep(record, values);
  const auto start = std::chrono::steady_clock::now();
  const double cpu_before = process_cpu_seconds();
  runner.submit_sweep(record.id);
  // A benchmark, not a test: polling with a sleep costs at most 5 ms of the figure. Every
  // 1 ms, the reads took 3 % of the two cores from the workers (perf).
  while (store.find_sweep(record.id)->status != kSucceeded) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  SweepTiming t;
  t.cpu = process_cpu_seconds() - cpu_before;
  t.wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  runner.stop(std::chrono::milliseconds(0));
  return t;
}

double run_sweeps(benchmark::State& state, const SweepSpec& spec,
                  const std::vector<std::string>& values) {
  use_server_malloc_settings();
  char pattern[] = "/tmp/smcsim_bench_XXXXXX";
  const std::string dir = mkdtemp(pattern);
  double cpu = 0.0;
  for (auto _ : state) {
    const SweepTiming t = time_sweep(dir, spec, values);
    state.SetIterationTime(t.wall);
    cpu += t.cpu;
  }
  std::filesystem::remove_all(dir);
  return cpu;
}

}  // namespace smcsim::server
