#pragma once
// What BM_SweepPoints and BM_Study share: one sweep run to its end through a fresh SQLite store
// and a JobRunner of 2 workers, timed from submit_sweep() until the sweep has succeeded.
#include <benchmark/benchmark.h>

#include <string>
#include <vector>

#include "sweeps/sweep_spec.hpp"

namespace smcsim::server {

/// Per benchmark iteration: a new database in a temporary folder, the sweep stored with
/// `values` (none for a study, whose planner adds its points), the runner started (untimed),
/// then timed until the sweep succeeds; the runner's stop is untimed again. Returns the CPU
/// seconds of the whole process over the timed parts.
double run_sweeps(benchmark::State& state, const SweepSpec& spec,
                  const std::vector<std::string>& values);

}  // namespace smcsim::server
