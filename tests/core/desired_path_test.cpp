#include "smcsim/desired_path.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <vector>

#include "controller_params.hpp"
#include "scenarios.hpp"
#include "smcsim/errors.hpp"
#include "smcsim/simulator.hpp"

namespace smcsim {
namespace {

// A run with the shared path must be the run without it, bit for bit (Trace's operator==
// compares the bits of every sample), with the same outcome and metrics.
void expect_same_run(const Scenario& s) {
  const Result alone = simulate(s);
  const DesiredPath path = precompute_desired_path(s);
  const Result shared = simulate(s, {}, &path);
  EXPECT_EQ(shared.outcome, alone.outcome);
  EXPECT_EQ(shared.message, alone.message);
  EXPECT_EQ(shared.trace.size(), alone.trace.size());
  EXPECT_TRUE(shared.trace == alone.trace);
  EXPECT_EQ(shared.metrics.rms_ee_error, alone.metrics.rms_ee_error);
  EXPECT_EQ(shared.metrics.torque_variation, alone.metrics.torque_variation);
  EXPECT_EQ(shared.metrics.reaching_time, alone.metrics.reaching_time);
}

TEST(DesiredPath, HoldsTheStatesTheSimulatorComputesAtEveryControlInstant) {
  const Scenario s;
  const DesiredPath path = precompute_desired_path(s);
  ASSERT_EQ(path.steps(), 5000);
  ASSERT_EQ(path.samples().size(), 5001u);
  EXPECT_EQ(path.control_period(), 1e-3);
  // Sample 0 without a reference, then each on the previous sample's q_d1 branch.
  const DesiredState d0 = desired_state(s.robot, s.trajectory, 0.0);
  EXPECT_EQ(path.samples()[0].q, d0.q);
  EXPECT_EQ(path.samples()[0].ddq, d0.ddq);
  const DesiredState d = desired_state(s.robot, s.trajectory, 1234 * 1e-3,
                                       path.samples()[1233].q[0]);
  const DesiredState at = path.at(1234);
  EXPECT_EQ(at.x, d.x);
  EXPECT_EQ(at.q, d.q);
  EXPECT_EQ(at.dq, d.dq);
  EXPECT_EQ(at.ddq, d.ddq);
  EXPECT_EQ(path.bytes(), 5001 * sizeof(DesiredPath::Sample));
}

class SharedPathRun : public ::testing::TestWithParam<Controller> {};

TEST_P(SharedPathRun, IsBitIdenticalOnThePaperCircle) {
  Scenario s;
  s.controller = GetParam();
  expect_same_run(s);
}

TEST_P(SharedPathRun, IsBitIdenticalOnALineWithAPayloadAndADisturbance) {
  expect_same_run(testing::disturbed_line(GetParam()));
}

TEST_P(SharedPathRun, IsBitIdenticalRecordingEveryThirdPeriodFromAnOffsetStart) {
  Scenario s;
  s.controller = GetParam();
  s.simulation.record_every = 3;
  s.simulation.q0 = Eigen::Vector2d(0.3, 0.7);
  s.torque_limit = Eigen::Vector2d(40.0, 20.0);
  expect_same_run(s);
}

INSTANTIATE_TEST_SUITE_P(Controllers, SharedPathRun, testing::kAllControllers,
                         testing::controller_name);

TEST(DesiredPath, RunsAcrossTheAtan2WrapAndThroughDivergenceUnchanged) {
  // q_d1 followed across the negative x axis, and a run that diverges before the end.
  Scenario across;
  across.trajectory = Circle{{-1.0, 0.2}, 0.5, 5.0, Elbow::kDown};
  expect_same_run(across);
  const Scenario diverging = testing::diverging_scenario();
  ASSERT_EQ(simulate(diverging).outcome, Outcome::kDiverged);
  expect_same_run(diverging);
}

TEST(DesiredPath, ACanceledRunStopsAtTheSameInstant) {
  Scenario s;
  const DesiredPath path = precompute_desired_path(s);
  const auto stop_halfway = [](double done) { return done < 0.5; };
  const Result alone = simulate(s, stop_halfway);
  const Result shared = simulate(s, stop_halfway, &path);
  ASSERT_EQ(shared.outcome, Outcome::kCanceled);
  EXPECT_EQ(shared.message, alone.message);
  EXPECT_TRUE(shared.trace == alone.trace);
}

TEST(DesiredPath, MatchesScenariosThatDifferOnlyOffThePath) {
  Scenario s;
  const DesiredPath path = precompute_desired_path(s);
  EXPECT_TRUE(matches(path, s));
  Scenario other = s;
  other.payload = 2.0;
  other.controller = SuperTwisting{};
  other.simulation.substeps = 8;
  other.simulation.record_every = 10;
  other.simulation.q0 = Eigen::Vector2d(0.1, 0.2);
  other.disturbance.constant = Eigen::Vector2d(1.0, 1.0);
  EXPECT_TRUE(matches(path, other));
  EXPECT_TRUE(simulate(other, {}, &path).trace == simulate(other).trace);
}

TEST(DesiredPath, IsRefusedForAnotherTrajectoryPeriodDurationOrRobot) {
  const Scenario s;
  const DesiredPath path = precompute_desired_path(s);
  std::vector<Scenario> others(7, s);
  others[0].trajectory = Line{};
  others[1].trajectory = Circle{.radius = 0.4};
  others[2].trajectory = Circle{.elbow = Elbow::kUp};
  others[3].simulation.control_period = 5e-4;
  others[4].simulation.duration = 4.0;
  others[5].robot.l2 = 0.9;
  others[6].robot.m2 = 1.5;  // the IK does not use it, but the key is the whole nominal arm
  for (std::size_t i = 0; i < others.size(); ++i) {
    EXPECT_FALSE(matches(path, others[i])) << "scenario " << i;
    EXPECT_THROW(simulate(others[i], {}, &path), std::invalid_argument) << "scenario " << i;
  }
  // A wrong scenario is still an InputError first: validation runs before the match.
  Scenario invalid = s;
  invalid.simulation.control_period = -1.0;
  EXPECT_THROW(simulate(invalid, {}, &path), InputError);
}

TEST(DesiredPath, RefusesAnEmptyOrOversizedGridAndAnInvalidPeriod) {
  const ArmModel arm;
  EXPECT_THROW(precompute_desired_path(arm, Circle{}, 1e-3, 0), std::invalid_argument);
  EXPECT_THROW(precompute_desired_path(arm, Circle{}, 1e-3, kMaxControlSteps + 1),
               std::invalid_argument);
  EXPECT_THROW(precompute_desired_path(arm, Circle{}, 0.0, 10), std::invalid_argument);
  EXPECT_THROW(precompute_desired_path(arm, Circle{}, std::nan(""), 10), std::invalid_argument);
}

}  // namespace
}  // namespace smcsim
