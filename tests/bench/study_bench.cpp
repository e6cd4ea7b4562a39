// Issue 12: what the study machinery (planner, store, pool) adds over bare simulations. A
// 1,000-simulation study on the paper scenario (PSO over tau0, c1, c2, boundary layer, 2
// workers, through the store and the pool) against the same number of paper simulations split
// over two threads. Target: the study takes at most 1.3x the bare simulations.
#include <benchmark/benchmark.h>
#include <stdlib.h>

#include <chrono>
#include <filesystem>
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

// The floor the study is measured against: the paper scenario 1,000 times on two threads,
// with the shared desired path the study's designs use too, two at a time through
// simulate_pair() as the pool runs them, so that the difference is the planner, the store and
// the pool. Wall seconds.
double time_bare_simulations() {
  const smcsim::Scenario scenario;
  const smcsim::DesiredPath path = smcsim::precompute_desired_path(scenario);
  const auto start = std::chrono::steady_clock::now();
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
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

void BM_Study(benchmark::State& state) {
  const double cpu = run_sweeps(state, parse_sweep_spec_text(kStudy), {});
  state.SetItemsProcessed(state.iterations() * kSimulations);  // simulations per second
  // CPU seconds of the process (both workers, the planner, the store) per simulation: against
  // the wall time it tells the work the machinery adds from the time the workers wait.
  state.counters["cpu_per_simulation"] = benchmark::Counter(
      cpu / static_cast<double>(state.iterations() * kSimulations));
}
BENCHMARK(BM_Study)->Unit(benchmark::kMillisecond)->UseManualTime()->Iterations(3);

void BM_BareSimulations(benchmark::State& state) {
  use_server_malloc_settings();
  for (auto _ : state) state.SetIterationTime(time_bare_simulations());
  state.SetItemsProcessed(state.iterations() * kSimulations);
}
BENCHMARK(BM_BareSimulations)->Unit(benchmark::kMillisecond)->UseManualTime()->Iterations(3);

// The target itself: the study against the bare simulations, run in turns (bare, study, bare,
// ...) so that both see the same machine. On this VM either one alone drifts by 10 % between
// runs a minute apart, which made BM_Study / BM_BareSimulations swing from 1.24 to 1.42.
// `ratio` is the study's total wall time over the bare simulations'; the time reported is the
// study's.
void BM_StudyOverBare(benchmark::State& state) {
  use_server_malloc_settings();
  char pattern[] = "/tmp/smcsim_bench_XXXXXX";
  const std::string dir = mkdtemp(pattern);
  const SweepSpec spec = parse_sweep_spec_text(kStudy);
  double bare = 0.0;
  double study = 0.0;
  for (auto _ : state) {
    bare += time_bare_simulations();
    const double wall = time_sweep(dir, spec, {}).wall;
    study += wall;
    state.SetIterationTime(wall);
  }
  std::filesystem::remove_all(dir);
  state.counters["bare_ms"] = 1e3 * bare / static_cast<double>(state.iterations());
  state.counters["ratio"] = study / bare;
}
BENCHMARK(BM_StudyOverBare)->Unit(benchmark::kMillisecond)->UseManualTime()->Iterations(10);

}  // namespace
