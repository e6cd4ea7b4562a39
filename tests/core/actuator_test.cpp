// The actuator inside the loop: its lag against the closed-form step response, the delay as an
// exact shift, the rate limit, fourth-order convergence with the lag integrated beside the arm,
// and the validation of its fields.
#include "smcsim/actuator.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <string>
#include <vector>

#include "smcsim/errors.hpp"
#include "test_util.hpp"
#include "smcsim/simulator.hpp"

namespace smcsim {
namespace {

constexpr auto kTau1 = static_cast<std::size_t>(Channel::kTau1);
constexpr auto kTau2 = static_cast<std::size_t>(Channel::kTau2);
constexpr auto kCmd1 = static_cast<std::size_t>(Channel::kTauCmd1);
constexpr auto kCmd2 = static_cast<std::size_t>(Channel::kTauCmd2);

using testing::input_error_path;

// A constant command: the componentwise relay on an arm started 1 rad behind its path, with a
// torque far too small to catch up within the run, so s_i > 0 and tau_c = tau0 throughout.
Scenario constant_command(double time_constant) {
  Scenario s;
  s.controller = Componentwise{{10.0, 10.0}, {2.0, 1.0}, {0.0, 0.0}};
  s.robot.m1 = 100.0;
  s.robot.m2 = 100.0;
  s.actuator.time_constant = {time_constant, time_constant};
  s.simulation.duration = 0.05;
  const DesiredState d0 = desired_state(s.robot, s.trajectory, 0.0);
  s.simulation.q0 = d0.q - Eigen::Vector2d(1.0, 1.0);
  return s;
}

// RK4 at h = Ts / 4 = T / 20 on the linear lag x' = -x / T: each step's amplification errs by
// z^5 / 120 (z = h / T), so after t / h steps the step response errs by (t / h) z^5 / 120
// e^(-t/T) <= z^4 / (120 e) = 1.9e-8 of its amplitude.
constexpr double kLagTolerance = 0.05 * 0.05 * 0.05 * 0.05 / (120.0 * 2.718) * 1.05;

TEST(Actuator, AStepCommandThroughTheLagReproducesOneMinusExpOfMinusTOverT) {
  const double t_c = 0.005;
  const Result r = simulate(constant_command(t_c));
  ASSERT_EQ(r.outcome, Outcome::kSucceeded);
  ASSERT_EQ(r.trace.channel_count(), kChannelCount);
  for (std::size_t k = 0; k < r.trace.size(); ++k) {
    const Sample s = r.trace.sample(k);
    ASSERT_EQ(s[kCmd1], 2.0) << "the command stays tau0: s1 > 0 at k = " << k;
    ASSERT_EQ(s[kCmd2], 1.0) << k;
    const double expected = 1.0 - std::exp(-s[0] / t_c);
    EXPECT_NEAR(s[kTau1], 2.0 * expected, 2.0 * kLagTolerance) << "t = " << s[0];
    EXPECT_NEAR(s[kTau2], 1.0 * expected, 1.0 * kLagTolerance) << "t = " << s[0];
  }
  EXPECT_EQ(r.trace.sample(0)[kTau1], 0.0) << "tau_a(0) = 0 on a lagged joint";
}

TEST(Actuator, ARateLimitMakesTheStepARampAtThatRate) {
  Scenario s = constant_command(0.005);
  s.actuator.rate_limit = Eigen::Vector2d(100.0, 1e9);  // joint 1: 100 N·m/s; joint 2 free
  const Result r = simulate(s);
  ASSERT_EQ(r.outcome, Outcome::kSucceeded);
  for (std::size_t k = 0; k < r.trace.size(); ++k) {
    const Sample x = r.trace.sample(k);
    // (2 - tau) / T > 100 while tau < 1.5: a ramp of 100 N·m/s up to t = 15 ms.
    if (x[0] <= 0.015) {
      EXPECT_NEAR(x[kTau1], 100.0 * x[0], 1e-9) << "t = " << x[0];
    }
    EXPECT_LE(x[kTau1], 2.0);
    EXPECT_NEAR(x[kTau2], 1.0 - std::exp(-x[0] / 0.005), kLagTolerance);
  }
}

TEST(Actuator, ADelayOfThreePeriodsShiftsTheCommandByExactlyThreeSamples) {
  Scenario s;  // the paper's chattering unit vector law: every sample's command differs
  s.actuator.delay_periods = 3;
  const Result r = simulate(s);
  ASSERT_EQ(r.outcome, Outcome::kSucceeded);
  ASSERT_GT(r.trace.size(), 100u);
  for (std::size_t k = 0; k < r.trace.size(); ++k) {
    const Sample x = r.trace.sample(k);
    if (k < 3) {
      EXPECT_EQ(x[kTau1], 0.0) << "nothing reaches the actuator before the first command";
      EXPECT_EQ(x[kTau2], 0.0);
    } else {
      const Sample earlier = r.trace.sample(k - 3);
      EXPECT_EQ(x[kTau1], earlier[kCmd1]) << k;
      EXPECT_EQ(x[kTau2], earlier[kCmd2]) << k;
    }
  }
}

TEST(Actuator, TheLaggedLoopConvergesAtFourthOrderInTheSubstep) {
  // A boundary-layer law is smooth in the state, and the command is held over each interval:
  // inside a hold the right-hand side (arm and lag) is smooth, so RK4's global error is
  // O(h^4). The reference is the same run at 256 substeps (its own error 256^4 below the
  // coarsest's, negligible).
  const auto run = [](int substeps) {
    Scenario s;
    s.controller = UnitVector{{10.0, 10.0}, 50.0, 1.0};
    s.actuator.time_constant = {0.004, 0.002};
    s.simulation.duration = 1.0;
    s.simulation.control_period = 0.004;
    s.simulation.substeps = substeps;
    const Result r = simulate(s);
    EXPECT_EQ(r.outcome, Outcome::kSucceeded);
    const Sample last = r.trace.sample(r.trace.size() - 1);
    return Eigen::Vector4d(last[1], last[2], last[3], last[4]);
  };
  const Eigen::Vector4d reference = run(256);
  const double e4 = (run(4) - reference).norm();
  const double e8 = (run(8) - reference).norm();
  const double e16 = (run(16) - reference).norm();
  // e16 is about 1e-11, far above the reference's error (16^4 / 256^4 of it) and the rounding
  // of 4,000 intervals (about 1e-13).
  ASSERT_GT(e16, 1e-12);
  // Halving h divides the error by 2^4 = 16 in the asymptotic range, which h = Ts / 4 = T_1 / 4
  // has reached: the observed order log2(e(h) / e(h/2)) within [3.6, 4.4]. (An order-3 method
  // gives 3; coarser, the next terms still weigh: 4.6 measured from 2 to 4 substeps.)
  const double order_a = std::log2(e4 / e8);
  const double order_b = std::log2(e8 / e16);
  EXPECT_GT(order_a, 3.6) << e4 << " " << e8;
  EXPECT_LT(order_a, 4.4) << e4 << " " << e8;
  EXPECT_GT(order_b, 3.6) << e8 << " " << e16;
  EXPECT_LT(order_b, 4.4) << e8 << " " << e16;
}

TEST(Actuator, TwoLaggedRunsAdvancedTogetherAreEachTheRunAloneBitForBit) {
  // Other laws, time constants (one joint without lag), a rate limit on one run only, a delay
  // and a sensor on the other: lane by lane the scalar run's operations.
  Scenario a;
  a.actuator.time_constant = {0.005, 0.0};
  a.actuator.delay_periods = 2;
  a.sensor.resolution = {1e-4, 1e-4};
  Scenario b;
  b.controller = Componentwise{{20.0, 10.0}, {80.0, 30.0}, {0.0, 0.1}};
  b.actuator.time_constant = {0.003, 0.008};
  b.actuator.rate_limit = Eigen::Vector2d(20000.0, 5000.0);
  b.simulation.duration = 3.0;
  ASSERT_TRUE(loop_shape(a).pairs_with(loop_shape(b)));
  const Result alone_a = simulate(a);
  const Result alone_b = simulate(b);
  ASSERT_EQ(alone_b.outcome, Outcome::kSucceeded);
  Simulation run_a(a);
  Simulation run_b(b);
  ASSERT_TRUE(can_advance_together(run_a, run_b));
  // The hooks say the runs advanced in one loop: their calls interleave (alone, every call of
  // the first would come before any of the second's).
  std::vector<int> order;
  const auto hook = [&order](int which) {
    return [&order, which](double) {
      order.push_back(which);
      return true;
    };
  };
  const std::array<Result, 2> pair = simulate_pair(a, b, hook(0), hook(1));
  EXPECT_EQ(pair[0].trace, alone_a.trace);
  EXPECT_EQ(pair[1].trace, alone_b.trace);
  ASSERT_GT(order.size(), 4u);
  EXPECT_EQ(order[0], 0);
  EXPECT_EQ(order[1], 1) << "the second run's hook comes in before the first has ended";
  // A lagged run and an unlagged one do not share a loop (and still give their own runs).
  Scenario c;
  EXPECT_FALSE(loop_shape(a).pairs_with(loop_shape(c)));
  const std::array<Result, 2> apart = simulate_pair(a, c);
  EXPECT_EQ(apart[0].trace, alone_a.trace);
  EXPECT_EQ(apart[1].trace, simulate(c).trace);
}

TEST(Actuator, AnIdealActuatorLeavesTheTraceAtSeventeenChannels) {
  const Scenario s;
  EXPECT_TRUE(s.actuator.ideal());
  EXPECT_TRUE(s.ideal_loop());
  EXPECT_EQ(simulate(s).trace.channel_count(), kIdealChannelCount);
}

TEST(Actuator, ValidationNamesTheField) {
  Scenario s;
  s.actuator.time_constant = {-0.001, 0.0};
  EXPECT_EQ(input_error_path(s), "/actuator/time_constant/0");
  s.actuator.time_constant = {0.0, std::nan("")};
  EXPECT_EQ(input_error_path(s), "/actuator/time_constant/1");
  s = Scenario{};
  s.actuator.delay_periods = kMaxDelayPeriods + 1;
  EXPECT_EQ(input_error_path(s), "/actuator/delay_periods");
  s.actuator.delay_periods = -1;
  EXPECT_EQ(input_error_path(s), "/actuator/delay_periods");
  s = Scenario{};
  s.actuator.rate_limit = Eigen::Vector2d(10.0, 10.0);
  EXPECT_EQ(input_error_path(s), "/actuator/rate_limit/0") << "a rate limit without a lag";
  s.actuator.time_constant = {0.005, 0.005};
  s.actuator.rate_limit = Eigen::Vector2d(10.0, 0.0);
  EXPECT_EQ(input_error_path(s), "/actuator/rate_limit/1");
  s.actuator.rate_limit = Eigen::Vector2d(10.0, 10.0);
  EXPECT_EQ(input_error_path(s), "");
  // A lag shorter than the RK4 step (Ts / substeps = 0.25 ms) cannot be integrated: RK4 on it
  // is unstable past h / T = 2.785 (measured: T = 1e-5 s diverged after 3 samples).
  s = Scenario{};
  s.actuator.time_constant = {0.005, 1e-4};
  EXPECT_EQ(input_error_path(s), "/actuator/time_constant/1");
  s.simulation.substeps = 10;  // h = 0.1 ms
  EXPECT_EQ(input_error_path(s), "");
  // A delay as long as the run: no command would ever reach the arm.
  s = Scenario{};
  s.simulation.duration = 0.5;
  s.actuator.delay_periods = 500;
  EXPECT_EQ(input_error_path(s), "/actuator/delay_periods");
  s.actuator.delay_periods = 499;
  EXPECT_EQ(input_error_path(s), "");
}

TEST(Actuator, ALongDelayThatDestabilisesTheLoopEndsAsADivergence) {
  Scenario s;
  s.controller = ComputedTorque{{400.0, 400.0}, {40.0, 40.0}};
  s.actuator.delay_periods = 60;  // 60 ms behind a 20 rad/s loop: far past its phase margin
  s.simulation.duration = 20.0;
  s.trajectory = Circle{};
  const Result r = simulate(s);
  EXPECT_EQ(r.outcome, Outcome::kDiverged) << r.message;
  ASSERT_FALSE(r.trace.empty());
  for (std::size_t c = 0; c < r.trace.channel_count(); ++c) {
    for (const double v : r.trace.column(c)) ASSERT_TRUE(std::isfinite(v));
  }
}

}  // namespace
}  // namespace smcsim
