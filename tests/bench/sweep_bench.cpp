// Issue 6: sweep points per second for a 1,000-point tau0 grid on the paper scenario with the
// server's 2 workers, through the store and the worker pool (no HTTP). Run with `make bench`.
#include <benchmark/benchmark.h>
#include <stdlib.h>

#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "log.hpp"
#include "smcsim/desired_path.hpp"
#include "smcsim/simulator.hpp"
#include "store/sqlite_store.hpp"
#include "sweep_run.hpp"
#include "sweeps/sweep_spec.hpp"

namespace {

using namespace smcsim::server;

void BM_SweepPoints(benchmark::State& state) {
  const auto points = static_cast<int>(state.range(0));
  const SweepSpec spec = parse_sweep_spec_text(
      R"({"mode": "grid", "vary": {"/controller/tau0": {"from": 10, "to": 500, "steps": )" +
      std::to_string(points) + R"(, "scale": "log"}}})");
  std::vector<std::string> values;
  for (const nlohmann::json& v : expand_points(spec)) values.push_back(v.dump());
  const double cpu = run_sweeps(state, spec, values);
  state.SetItemsProcessed(state.iterations() * points);  // points per second
  // CPU a point costs, all threads together: on a machine shared with other work, where the
  // workers (at nice 10) get only part of the cores, points/s says little and this still
  // holds; 2 workers on 2 free cores make about 2 / cpu_per_point points/s.
  state.counters["cpu_per_point"] = benchmark::Counter(
      cpu / static_cast<double>(state.iterations() * points), benchmark::Counter::kDefaults);
}
BENCHMARK(BM_SweepPoints)->Arg(1000)->Unit(benchmark::kMillisecond)->UseManualTime()->Iterations(3);

}  // namespace

namespace {

// Issue 7's end-to-end target needs storage well under the 2.75 ms a paper job simulates:
// one job's insert, claim and finish with its 5001-sample trace (17 BLOBs, 680 kB).
// The store's part of a finished paper job, as this benchmark always measured it: insert, claim
// and the finish transaction with the trace. Since issue 15 the trace arrives encoded (the
// worker encodes it before the call, outside the store's lock): BM_EncodeTrace is that part,
// and BM_StoreJobWithTrace/encode the two together.
void BM_StoreJobWithTrace(benchmark::State& state) {
  const bool encode_each = state.range(0) != 0;
  const smcsim::Scenario scenario;
  const smcsim::Result result = smcsim::simulate(scenario);
  const smcsim::DesiredPath path = smcsim::precompute_desired_path(scenario);
  const EncodedTrace once = encode_trace(result.trace, &scenario, &path);
  std::size_t stored_bytes = 0;
  char pattern[] = "/tmp/smcsim_bench_XXXXXX";
  const std::string dir = mkdtemp(pattern);
  {
    SqliteStore store(dir + "/bench.db");
    std::int64_t n = 0;
    for (auto _ : state) {
      char id[33];
      std::snprintf(id, sizeof id, "%032lld", static_cast<long long>(n++));
      store.insert(id, std::nullopt, "{}", std::nullopt, now_rfc3339(), std::nullopt,
                   kUnlimitedQueue);
      const std::vector<JobClaim> claimed = store.claim_jobs(now_rfc3339(), 1);
      JobOutcome outcome;
      outcome.attempt = claimed.at(0).attempt;
      outcome.status = kSucceeded;
      outcome.finished_at = now_rfc3339();
      outcome.metrics = "{}";
      EncodedTrace encoded;
      if (encode_each) encoded = encode_trace(result.trace, &scenario, &path);
      const EncodedTrace& stored = encode_each ? encoded : once;
      stored_bytes = stored.bytes();
      outcome.trace = &stored;
      store.finish(id, outcome);
    }
    state.counters["stored_bytes"] = static_cast<double>(stored_bytes);
    state.SetItemsProcessed(state.iterations());
    state.SetBytesProcessed(state.iterations() *
                            static_cast<std::int64_t>(result.trace.size() * 17 * sizeof(double)));
  }
  std::filesystem::remove_all(dir);
}
BENCHMARK(BM_StoreJobWithTrace)
    ->ArgName("encode")
    ->Arg(0)
    ->Arg(1)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// The codec alone on the paper trace: encoding as the runner does (shared path), and decoding
// it back (replay without a path, as a download does).
void BM_EncodeTrace(benchmark::State& state) {
  const smcsim::Scenario scenario;
  const smcsim::Result result = smcsim::simulate(scenario);
  const smcsim::DesiredPath path = smcsim::precompute_desired_path(scenario);
  std::size_t bytes = 0;
  for (auto _ : state) {
    const EncodedTrace e = encode_trace(result.trace, &scenario, &path);
    bytes = e.bytes();
    benchmark::DoNotOptimize(e.blocks.data());
  }
  state.counters["stored_bytes"] = static_cast<double>(bytes);
  state.counters["raw_bytes"] = static_cast<double>(result.trace.size() * 17 * sizeof(double));
}
BENCHMARK(BM_EncodeTrace)->Unit(benchmark::kMicrosecond);

void BM_DecodeTrace(benchmark::State& state) {
  const smcsim::Scenario scenario;
  const smcsim::Result result = smcsim::simulate(scenario);
  const EncodedTrace e = encode_trace(result.trace, &scenario);
  // Block by block into one reused buffer, as a download streams it.
  std::vector<smcsim::Sample> block;
  for (auto _ : state) {
    TraceDecoder decoder(e.header, &scenario);
    for (const std::string& b : e.blocks) decoder.next_block(b, block);
    benchmark::DoNotOptimize(block.data());
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(result.trace.size()));
}
BENCHMARK(BM_DecodeTrace)->Unit(benchmark::kMicrosecond);

}  // namespace
