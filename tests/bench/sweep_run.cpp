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

double run_sweeps(benchmark::State& state, const SweepSpec& spec,
                  const std::vector<std::string>& values) {
  // As server/main.cpp, both: a trim threshold alone also fixes the mmap threshold at its
  // default 128 kB, and every simulation's 680 kB trace became a fresh mmap, page-faulted in.
  mallopt(M_TRIM_THRESHOLD, 128 * 1024 * 1024);
  mallopt(M_MMAP_THRESHOLD, 32 * 1024 * 1024);
  char pattern[] = "/tmp/smcsim_bench_XXXXXX";
  const std::string dir = mkdtemp(pattern);
  double cpu = 0.0;
  for (auto _ : state) {
    state.PauseTiming();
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
    state.ResumeTiming();
    const double cpu_before = process_cpu_seconds();
    runner.submit_sweep(record.id);
    // A benchmark, not a test: polling with a sleep costs at most 5 ms of the figure. Every
    // 1 ms, the reads took 3 % of the two cores from the workers (perf).
    while (store.find_sweep(record.id)->status != kSucceeded) {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    cpu += process_cpu_seconds() - cpu_before;
    state.PauseTiming();
    runner.stop(std::chrono::milliseconds(0));
    state.ResumeTiming();
  }
  std::filesystem::remove_all(dir);
  return cpu;
}

}  // namespace smcsim::server
