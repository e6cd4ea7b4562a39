// Release-build performance targets of the core (issue 3): the paper scenario in under 2 ms on
// one core, about 25 ns per RK4 stage. Run with `make bench`.
#include <benchmark/benchmark.h>
#include <malloc.h>

#include <vector>

#include "smcsim/arm.hpp"
#include "smcsim/controllers.hpp"
#include "smcsim/desired_path.hpp"
#include "smcsim/integrator.hpp"
#include "smcsim/kinematics.hpp"
#include "smcsim/metrics.hpp"
#include "smcsim/simulator.hpp"
#include "smcsim/trace.hpp"
#include "smcsim/trajectory.hpp"
#include "smcsim/trig.hpp"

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

// Issue 26: the paper scenario on a plant that chatters for real reasons, as the README's worked
// study models it: a 5 ms first-order actuator on both joints, 16-bit encoders, the velocity by
// differencing through a 100 Hz low-pass. Budget: at most 1.5 times BM_PaperScenario (23
// channels recorded, the lag integrated in every RK4 stage, and a second pair of spectra for the
// *_cmd metrics). Registered right after it, so that both run on the same heap settings (the
// pair benchmarks below change them, and a trace that is trimmed and faulted in again on every
// run costs a fifth more).
Scenario measured_scenario() {
  Scenario s;
  s.controller = UnitVector{{10.0, 10.0}, 50.0, 0.2};
  s.actuator.time_constant = {0.005, 0.005};
  s.sensor.resolution = {2.0 * 3.141592653589793 / 65536.0, 2.0 * 3.141592653589793 / 65536.0};
  s.sensor.velocity = VelocityEstimate::kDifference;
  s.sensor.velocity_cutoff = 100.0;
  return s;
}

void BM_MeasuredScenario(benchmark::State& state) {
  const Scenario scenario = measured_scenario();
  for (auto _ : state) {
    Result r = simulate(scenario);
    benchmark::DoNotOptimize(r.metrics.rms_ee_error);
  }
  state.SetItemsProcessed(state.iterations() * scenario.control_steps() *
                          scenario.simulation.substeps);
}
BENCHMARK(BM_MeasuredScenario)->Unit(benchmark::kMillisecond);

// Issue 12: the paper scenario as one point of a sweep runs it, with the desired states
// precomputed once (outside the timed loop) and shared.
void BM_PaperScenarioSharedDesired(benchmark::State& state) {
  const Scenario scenario;
  const DesiredPath path = precompute_desired_path(scenario);
  for (auto _ : state) {
    Result r = simulate(scenario, {}, &path);
    benchmark::DoNotOptimize(r.metrics.rms_ee_error);
  }
  state.SetItemsProcessed(state.iterations() * scenario.control_steps() *
                          scenario.simulation.substeps);
}
BENCHMARK(BM_PaperScenarioSharedDesired)->Unit(benchmark::kMillisecond);

// What sharing saves: the paper scenario's 5,001 desired states computed once.
void BM_PrecomputeDesiredPath(benchmark::State& state) {
  const Scenario scenario;
  for (auto _ : state) {
    const DesiredPath path = precompute_desired_path(scenario);
    benchmark::DoNotOptimize(path.samples().data());
  }
}
BENCHMARK(BM_PrecomputeDesiredPath)->Unit(benchmark::kMillisecond);

// Issue 12's yardstick: the paper scenario's integration and nothing else, with the desired
// states computed before the timed loop. A plain ZOH loop: the unit vector law written out,
// RK4 on (q, dq, cos q2, sin q2) as the simulator does, the tip by forward kinematics, the 17
// channels pushed into a reserved Trace; no validation, no hook, no metrics. Out of line, as
// the simulator's loop is: inlined into the benchmark's own loop GCC spilled the RK4 state.
using PlantState = Eigen::Matrix<double, 6, 1>;

__attribute__((noinline)) Trace reference_loop(const ArmModel& arm,
                                               const std::vector<DesiredState>& desired,
                                               double ts, int substeps) {
  const auto steps = static_cast<std::int64_t>(desired.size()) - 1;
  const double h = ts / substeps;
  const UnitVector law;
  Trace trace(desired.size());
  Eigen::Vector2d q = desired[0].q, dq = desired[0].dq;
  for (std::int64_t k = 0;; ++k) {
    const DesiredState& d = desired[static_cast<std::size_t>(k)];
    const double t = static_cast<double>(k) * ts;
    const Eigen::Vector2d s = law.c.cwiseProduct(d.q - q) + (d.dq - dq);
    const double norm = s.norm();
    const Eigen::Vector2d tau =
        norm == 0.0 ? Eigen::Vector2d::Zero() : Eigen::Vector2d((law.tau0 / norm) * s);
    const Eigen::Vector2d tip = forward_kinematics(arm, q);
    trace.push_back({t, q[0], q[1], dq[0], dq[1], d.q[0], d.q[1], d.dq[0], d.dq[1], s[0], s[1],
                     tau[0], tau[1], tip[0], tip[1], d.x[0], d.x[1]});
    if (k == steps) break;
    const auto rhs = [&](double, const PlantState& p) __attribute__((always_inline))
                         -> PlantState {
      const Eigen::Vector2d v = p.segment<2>(2);
      PlantState dp;
      dp << v, forward_dynamics(arm, ElbowTrig{p[4], p[5]}, v, tau), -p[5] * v[1], p[4] * v[1];
      return dp;
    };
    const SinCos elbow = sin_cos(q[1]);
    PlantState p;
    p << q, dq, elbow.cos, elbow.sin;
    for (int i = 0; i < substeps; ++i) p = rk4_step(rhs, t + i * h, p, h);
    q = p.head<2>();
    dq = p.segment<2>(2);
  }
  return trace;
}

void BM_ReferenceLoop(benchmark::State& state) {
  const Scenario scenario;
  const std::int64_t steps = scenario.control_steps();
  const double ts = scenario.simulation.control_period;
  std::vector<DesiredState> desired;
  desired.push_back(desired_state(scenario.robot, scenario.trajectory, 0.0));
  for (std::int64_t k = 1; k <= steps; ++k) {
    desired.push_back(desired_state(scenario.robot, scenario.trajectory,
                                    static_cast<double>(k) * ts, desired.back().q[0]));
  }
  for (auto _ : state) {
    const Trace trace = reference_loop(scenario.robot, desired, ts, scenario.simulation.substeps);
    benchmark::DoNotOptimize(trace.column(0).data());
  }
  state.SetItemsProcessed(state.iterations() * steps * scenario.simulation.substeps);
}
BENCHMARK(BM_ReferenceLoop)->Unit(benchmark::kMillisecond);

// The same with the heap settings the server uses (mallopt M_TRIM_THRESHOLD and
// M_MMAP_THRESHOLD, server/main.cpp): freed trace memory is kept for the next run instead of
// being page-faulted in again. Any mallopt also ends glibc's dynamic mmap threshold for the
// rest of the process, so the benchmarks above, which allocate a trace per run, come first:
// after a trim-threshold-only mallopt each 680 kB trace was a fresh mmap (BM_ReferenceLoop
// 2.73 against 1.00 ms).
void BM_PaperScenarioServerHeap(benchmark::State& state) {
  mallopt(M_TRIM_THRESHOLD, 128 * 1024 * 1024);
  mallopt(M_MMAP_THRESHOLD, 32 * 1024 * 1024);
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

// Two sweep points at once (simulate_pair: two SIMD lanes through every RK4 stage), tau0 = 50
// and 60 on the shared path, with the server's heap settings as above (two traces a run).
// per_run is the figure to hold against BM_PaperScenarioSharedDesired.
void BM_PaperScenarioPairSharedDesired(benchmark::State& state) {
  mallopt(M_TRIM_THRESHOLD, 128 * 1024 * 1024);
  mallopt(M_MMAP_THRESHOLD, 32 * 1024 * 1024);
  const Scenario a;
  Scenario b;
  std::get<UnitVector>(b.controller).tau0 = 60.0;
  const DesiredPath path = precompute_desired_path(a);
  for (auto _ : state) {
    std::array<Result, 2> r = simulate_pair(a, b, {}, {}, &path, &path);
    benchmark::DoNotOptimize(r[1].metrics.rms_ee_error);
  }
  mallopt(M_TRIM_THRESHOLD, 128 * 1024);
  state.SetItemsProcessed(state.iterations() * 2 * a.control_steps() * a.simulation.substeps);
  state.counters["per_run"] = benchmark::Counter(static_cast<double>(state.iterations() * 2),
                                                 benchmark::Counter::kIsRate |
                                                     benchmark::Counter::kInvert);
}
BENCHMARK(BM_PaperScenarioPairSharedDesired)->Unit(benchmark::kMillisecond);

// Two runs of the measured scenario with seeded noise on q (Box-Muller per angle per instant)
// in one loop, the lag in two more columns of lanes; per_run against
// BM_PaperScenarioPairSharedDesired's, on the same heap settings.
void BM_NoisyPairSharedDesired(benchmark::State& state) {
  mallopt(M_TRIM_THRESHOLD, 128 * 1024 * 1024);
  mallopt(M_MMAP_THRESHOLD, 32 * 1024 * 1024);
  Scenario a = measured_scenario();
  a.sensor.noise.q = {1e-5, 1e-5};
  a.sensor.noise.seed = 1;
  Scenario b = a;
  b.sensor.noise.seed = 2;
  const DesiredPath path = precompute_desired_path(a);
  for (auto _ : state) {
    std::array<Result, 2> r = simulate_pair(a, b, {}, {}, &path, &path);
    benchmark::DoNotOptimize(r[1].metrics.rms_ee_error);
  }
  mallopt(M_TRIM_THRESHOLD, 128 * 1024);
  state.counters["per_run"] = benchmark::Counter(static_cast<double>(state.iterations() * 2),
                                                 benchmark::Counter::kIsRate |
                                                     benchmark::Counter::kInvert);
}
BENCHMARK(BM_NoisyPairSharedDesired)->Unit(benchmark::kMillisecond);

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
