// The stepping loop must not touch the heap (issue 3): the trace is reserved up front and every
// per-step quantity is a fixed-size Eigen type. This suite replaces the global operator new to
// count allocations, so it lives in its own executable.
#include <gtest/gtest.h>

#include "controller_params.hpp"

#include <array>
#include <atomic>
#include <cstdlib>
#include <new>

#include "smcsim/desired_path.hpp"
#include "smcsim/simulator.hpp"

namespace {
std::atomic<long> g_allocations{0};
}  // namespace

void* operator new(std::size_t size) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept {
  std::free(p);
}
void operator delete(void* p, std::size_t) noexcept {
  std::free(p);
}

namespace smcsim {

namespace {

long allocations_of(const Scenario& scenario, const DesiredPath* path = nullptr) {
  // A first run makes the FFT plan that the thread keeps for this trace length
  // (torque_spectrum, after the loop): its O(log n) allocations are not the loop's.
  simulate(scenario);
  const long before = g_allocations.load();
  const Result r = simulate(scenario, {}, path);
  const long after = g_allocations.load();
  EXPECT_EQ(r.outcome, Outcome::kSucceeded) << r.message;
  return after - before;
}

Scenario with_duration(Controller controller, double duration) {
  Scenario s;
  s.controller = controller;
  s.simulation.duration = duration;
  s.trajectory = Circle{.period = duration};
  return s;
}

class NoHeapInStepLoop : public ::testing::TestWithParam<Controller> {};

TEST_P(NoHeapInStepLoop, AllocationsDoNotGrowWithTheNumberOfSteps) {
  // 500 versus 5000 control steps: any allocation inside the loop would add >= 4500.
  const long short_run = allocations_of(with_duration(GetParam(), 0.5));
  const long long_run = allocations_of(with_duration(GetParam(), 5.0));
  EXPECT_EQ(long_run, short_run);
  EXPECT_GT(short_run, 0);  // the counter really sees simulate()'s reservations
}

TEST_P(NoHeapInStepLoop, NorWithASharedDesiredPath) {
  const Scenario short_scenario = with_duration(GetParam(), 0.5);
  const Scenario long_scenario = with_duration(GetParam(), 5.0);
  const DesiredPath short_path = precompute_desired_path(short_scenario);
  const DesiredPath long_path = precompute_desired_path(long_scenario);
  EXPECT_EQ(allocations_of(long_scenario, &long_path), allocations_of(short_scenario, &short_path));
}

long pair_allocations_of(const Scenario& scenario) {
  simulate(scenario);  // the FFT plan, as above
  Scenario other = scenario;
  other.payload = 1.0;
  const long before = g_allocations.load();
  const std::array<Result, 2> r = simulate_pair(scenario, other);
  const long after = g_allocations.load();
  EXPECT_EQ(r[0].outcome, Outcome::kSucceeded) << r[0].message;
  EXPECT_EQ(r[1].outcome, Outcome::kSucceeded) << r[1].message;
  return after - before;
}

TEST_P(NoHeapInStepLoop, NorWithTwoRunsInOneLoop) {
  EXPECT_EQ(pair_allocations_of(with_duration(GetParam(), 5.0)),
            pair_allocations_of(with_duration(GetParam(), 0.5)));
}

INSTANTIATE_TEST_SUITE_P(Controllers, NoHeapInStepLoop, testing::kAllControllers,
                         testing::controller_name);

}  // namespace
}  // namespace smcsim
