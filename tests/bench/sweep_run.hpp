#pragma once
// What BM_SweepPoints and BM_Study share: one sweep run to its end through a fresh SQLite store
// and a JobRunner of 2 workers, timed from submit_sweep() until the sweep has succeeded.
#include <benchmark/benchmark.h>

#include <string>
#include <vector>

#include "sweeps/sweep_spec.hpp"

namespace smcsim::server {

/// The wall and CPU seconds (the whole process: both workers, the planner, the store) of one
/// sweep run.
struct SweepTiming {
  double wall = 0.0;
  double cpu = 0.0;
};

/// One run: a new database in `dir`, the sweep stored with `values` (none for a study, whose
/// planner adds its points), the runner started (untimed), then timed from submit_sweep()
/// until the sweep succeeds; the runner's stop is untimed again.
SweepTiming time_sweep(const std::string& dir, const SweepSpec& spec,
                       const std::vector<std::string>& values);

/// time_sweep() once a benchmark iteration (manual time: register with UseManualTime()) in a
/// temporary folder. Returns the CPU seconds over all iterations.
double run_sweeps(benchmark::State& state, const SweepSpec& spec,
                  const std::vector<std::string>& values);

/// The allocator settings of server/main.cpp, which the benchmarks run under too.
void use_server_malloc_settings();

}  // namespace smcsim::server
