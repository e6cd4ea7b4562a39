// Issue 12: what the study machinery (planner, store, pool) adds over bare simulations. A
// 1,000-simulation study on the paper scenario (CMA-ES over tau0, c1, c2, boundary layer, 2
// workers, through the store and the pool) against the same number of paper simulations split
// over two threads. Target: the study takes at most 1.3x the bare simulations.
#include <benchmark/benchmark.h>
#include <malloc.h>
#include <stdlib.h>

#include <chrono>
#include <filesystem>
#include <thread>

#include "jobs/bounds_cache.hpp"
#include "jobs/job_runner.hpp"
#include "log.hpp"
#include "metrics.hpp"
#include "smcsim/desired_path.hpp"
#include "smcsim/simulator.hpp"
#include "store/sqlite_store.hpp"
#include "sweeps/sweep_spec.hpp"

namespace {

using namespace smcsim::server;

constexpr int kSimulations = 1000;

const char* const kStudy = R"({"mode": "optimize",
  "vary": {"/controller/tau0": {"from": 10, "to": 300, "scale": "log"},
           "/controller/c/0": {"from": 1, "to": 40}, "/controller/c/1": {"from": 1, "to": 40},
           "/controller/boundary_layer": {"from": 0, "to": 0.5}},
  "objectives": [{"metric": "torque_variation"}],
  "constraints": [{"metric": "rms_ee_error", "max": 0.002}],
  "algorithm": {"name": "pso", "population": 20, "seed": 1}, "budget": 1000})";

void BM_Study(benchmark::State& state) {
  // As server/main.cpp, both: a trim threshold alone also fixes the mmap threshold at its
  // default 128 kB, and every simulation's 680 kB trace would be a fresh mmap.
  mallopt(M_TRIM_THRESHOLD, 128 * 1024 * 1024);
  mallopt(M_MMAP_THRESHOLD, 32 * 1024 * 1024);
  const SweepSpec spec = parse_sweep_spec_text(kStudy);
  char pattern[] = "/tmp/smcsim_bench_XXXXXX";
  const std::string dir = mkdtemp(pattern);
  for (auto _ : state) {
    state.PauseTiming();
    std::filesystem::remove(dir + "/bench.db");
    SqliteStore store(dir + "/bench.db");
    Metrics metrics;
    BoundsCache bounds;
    SweepRecord record;
    record.id = "0123456789abcdef0123456789abcdef";
    record.mode = "optimize";
    record.spec = spec.request;
    record.total = spec.total_points();
    record.created_at = now_rfc3339();
    JobRunner runner(store, metrics, bounds, 2);
    store.insert_sweep(record, {});
    state.ResumeTiming();
    runner.submit_sweep(record.id);
    // A benchmark, not a test: polling with a sleep costs at most 5 ms of the figure. Every
    // 1 ms, the reads took 3 % of the two cores from the workers (perf).
    while (store.find_sweep(record.id)->status != kSucceeded) {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    state.PauseTiming();
    runner.stop(std::chrono::milliseconds(0));
    state.ResumeTiming();
  }
  std::filesystem::remove_all(dir);
  state.SetItemsProcessed(state.iterations() * kSimulations);  // simulations per second
}
BENCHMARK(BM_Study)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(3);

// The floor the study is measured against: the paper scenario 1,000 times on two threads,
// with the shared desired path the study's designs use too, two at a time through
// simulate_pair() as the pool runs them, so that the difference is the planner, the store and
// the pool.
void BM_BareSimulations(benchmark::State& state) {
  mallopt(M_TRIM_THRESHOLD, 128 * 1024 * 1024);
  mallopt(M_MMAP_THRESHOLD, 32 * 1024 * 1024);
  const smcsim::Scenario scenario;
  const smcsim::DesiredPath path = smcsim::precompute_desired_path(scenario);
  for (auto _ : state) {
    std::vector<std::thread> threads;
    for (int w = 0; w < 2; ++w) {
      threads.emplace_back([&] {
        for (int i = 0; i < kSimulations / 4; ++i) {
          benchmark::DoNotOptimize(
              smcsim::simulate_pair(scenario, scenario, {}, {}, &path, &path)[1].metrics);
        }
      });
    }
    for (std::thread& t : threads) t.join();
  }
  state.SetItemsProcessed(state.iterations() * kSimulations);
}
BENCHMARK(BM_BareSimulations)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(3);

}  // namespace
