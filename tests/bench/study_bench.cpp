// Issue 12: what the study machinery (planner, store, pool) adds over bare simulations. A
// 1,000-simulation study on the paper scenario (PSO over tau0, c1, c2, boundary layer, 2
// workers, through the store and the pool) against the same number of paper simulations split
// over two threads. Target: the study takes at most 1.3x the bare simulations.
#include <benchmark/benchmark.h>
#include <malloc.h>

#include <thread>
#include <vector>

#include "smcsim/desired_path.hpp"
#include "smcsim/simulator.hpp"
#include "sweep_run.hpp"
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
  const double cpu = run_sweeps(state, parse_sweep_spec_text(kStudy), {});
  state.SetItemsProcessed(state.iterations() * kSimulations);  // simulations per second
  // CPU seconds of the process (both workers, the planner, the store) per simulation: against
  // the wall time it tells the work the machinery adds from the time the workers wait.
  state.counters["cpu_per_simulation"] = benchmark::Counter(
      cpu / static_cast<double>(state.iterations() * kSimulations));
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
