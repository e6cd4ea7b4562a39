// Release-build performance targets of the core (issue 3): the paper scenario in under 2 ms on
// one core, about 25 ns per RK4 stage. Run with `make bench`.
#include <benchmark/benchmark.h>
#include <malloc.h>

#include "smcsim/arm.hpp"
#include "smcsim/controllers.hpp"
#include "smcsim/metrics.hpp"
#include "smcsim/simulator.hpp"
#include "smcsim/trajectory.hpp"

namespace {

using namespace smcsim;

void BM_PaperScenario(benchmark::State& state) {
  const Scenario scenario;  // unit_vector, tau0 = 50, c = (10, 10), Ts = 1 ms, 4 substeps, 5 s
  std::size_t samples = 0;
  for (auto _ : state) {
    Result r = simulate(scenario);
    samples = r.trace.size();
    benchmark::DoNotOptimize(r.metrics.rms_ee_error);
  }
  const auto steps = scenario.control_steps() * scenario.simulation.substeps;
  state.SetItemsProcessed(state.iterations() * steps);  // RK4 steps per second
  state.counters["samples"] = static_cast<double>(samples);
  // Seconds per RK4 stage (a dynamics evaluation), shown with an SI prefix: budget about 25n.
  state.counters["s_per_rk4_stage"] =
      benchmark::Counter(static_cast<double>(state.iterations() * steps * 4),
                         benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_PaperScenario)->Unit(benchmark::kMillisecond);

// The same with the heap setting the server uses (mallopt M_TRIM_THRESHOLD, server/main.cpp):
// freed trace memory is kept for the next run instead of being page-faulted in again.
void BM_PaperScenarioServerHeap(benchmark::State& state) {
  mallopt(M_TRIM_THRESHOLD, 128 * 1024 * 1024);
  const Scenario scenario;
  for (auto _ : state) {
    Result r = simulate(scenario);
    benchmark::DoNotOptimize(r.metrics.rms_ee_error);
  }
  mallopt(M_TRIM_THRESHOLD, 128 * 1024);  // glibc's default, for the benchmarks after this one
  state.SetItemsProcessed(state.iterations() * scenario.control_steps() *
                          scenario.simulation.substeps);
}
BENCHMARK(BM_PaperScenarioServerHeap)->Unit(benchmark::kMillisecond);

// compute_metrics as simulate() calls it at the end of every run: the paper scenario's 5001
// samples, two real FFTs of 8192 points for the chattering metrics included.
void BM_ComputeMetrics(benchmark::State& state) {
  const Result run = simulate(Scenario{});
  const MetricOptions options;
  for (auto _ : state) {
    const Metrics m = compute_metrics(run.trace, options);
    benchmark::DoNotOptimize(m.chattering_power);
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(run.trace.size()));
  state.counters["samples"] = static_cast<double>(run.trace.size());
}
BENCHMARK(BM_ComputeMetrics)->Unit(benchmark::kMicrosecond);

void BM_ForwardDynamics(benchmark::State& state) {
  const ArmModel model;
  Eigen::Vector2d q(0.3, 1.2), dq(0.5, -0.7), tau(10.0, -3.0);
  for (auto _ : state) {
    benchmark::DoNotOptimize(q);
    const Eigen::Vector2d ddq = forward_dynamics(model, q, dq, tau);
    benchmark::DoNotOptimize(ddq);
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_ForwardDynamics);

void BM_ControllerStep(benchmark::State& state) {
  const ArmModel model;
  const Controller law = UnitVector{};
  const DesiredState d = desired_state(model, Circle{}, 1.3);
  ControllerState cs;
  Eigen::Vector2d q = d.q + Eigen::Vector2d(1e-3, -2e-3), dq = d.dq;
  for (auto _ : state) {
    benchmark::DoNotOptimize(q);
    const ControlOutput u = control(law, model, cs, q, dq, d, 1e-3);
    benchmark::DoNotOptimize(u);
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_ControllerStep);

void BM_DesiredState(benchmark::State& state) {
  const ArmModel model;
  const Trajectory path = Circle{};
  double t = 0.0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(t);
    const DesiredState d = desired_state(model, path, t);
    benchmark::DoNotOptimize(d);
    t = t > 5.0 ? 0.0 : t + 1e-3;
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_DesiredState);

}  // namespace

#if SMCSIM_BENCH_PLOTS
#include "plots/plots.hpp"

namespace {

// Issue 5's budget: any plot of a 1e6-sample job renders in under 50 ms and is under 400 KB.
void BM_RenderDashboard(benchmark::State& state) {
  Scenario s;
  s.simulation.duration = 999.999;  // 999999 control periods: 1e6 samples
  s.simulation.substeps = 1;
  s.trajectory = Circle{.period = 999.999};
  const Result r = simulate(s);
  plots::PlotContext ctx;
  ctx.title = "paper scenario, 1e6 samples";
  ctx.torque_ref = std::array<double, 2>{50.0, 50.0};
  ctx.c = std::array<double, 2>{10.0, 10.0};
  std::size_t bytes = 0;
  for (auto _ : state) {
    const std::string svg = plots::render_plot("dashboard", r.trace, ctx, plots::kDashboardWidth,
                                               plots::kDashboardHeight, false);
    bytes = svg.size();
    benchmark::DoNotOptimize(svg.data());
  }
  state.counters["samples"] = static_cast<double>(r.trace.size());
  state.counters["svg_bytes"] = static_cast<double>(bytes);
}
BENCHMARK(BM_RenderDashboard)->Unit(benchmark::kMillisecond);

}  // namespace
#endif
