#include "smcsim/trace_replay.hpp"

#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdint>

#include "controller_params.hpp"
#include "scenarios.hpp"
#include "smcsim/desired_path.hpp"
#include "smcsim/simulator.hpp"

namespace smcsim {
namespace {

Eigen::Vector2d pair(const Trace& trace, Channel a, Channel b, std::size_t j) {
  return {trace[a][j], trace[b][j]};
}

// Channels whose replayed bits differ from the recorded ones somewhere in the run.
std::vector<std::string_view> replay_mismatches(const Scenario& s, const Trace& trace,
                                                const DesiredPath* path = nullptr) {
  TraceReplay replay(s, path);
  std::array<bool, kIdealChannelCount> differs{};
  for (std::size_t j = 0; j < trace.size(); ++j) {
    const Sample sample = replay.next(pair(trace, Channel::kQ1, Channel::kQ2, j),
                                      pair(trace, Channel::kDq1, Channel::kDq2, j));
    for (std::size_t c = 0; c < kIdealChannelCount; ++c) {
      if (std::bit_cast<std::uint64_t>(sample[c]) !=
          std::bit_cast<std::uint64_t>(trace.column(c)[j])) {
        differs[c] = true;
      }
    }
  }
  std::vector<std::string_view> names;
  for (std::size_t c = 0; c < kIdealChannelCount; ++c) {
    if (differs[c]) names.push_back(kChannelNames[c]);
  }
  return names;
}

class Replay : public ::testing::TestWithParam<Controller> {};

TEST_P(Replay, RecomputesEveryChannelOfThePaperCircleBitForBit) {
  Scenario s;
  s.controller = GetParam();
  const Result r = simulate(s);
  EXPECT_TRUE(replay_mismatches(s, r.trace).empty());
  const DesiredPath path = precompute_desired_path(s);
  EXPECT_TRUE(replay_mismatches(s, r.trace, &path).empty());
}

TEST_P(Replay, RecomputesALineWithPayloadDisturbanceTorqueLimitAndOffsetStart) {
  Scenario s = testing::disturbed_line(GetParam());
  s.torque_limit = Eigen::Vector2d(40.0, 20.0);
  s.simulation.q0 = Eigen::Vector2d(0.3, 0.7);
  EXPECT_TRUE(replay_mismatches(s, simulate(s).trace).empty());
}

TEST_P(Replay, FollowsTheDesiredPathThroughUnrecordedInstants) {
  // 5000 periods recorded every 7th: the last sample is at t = duration, off the stride.
  Scenario s;
  s.controller = GetParam();
  s.simulation.record_every = 7;
  const Result r = simulate(s);
  ASSERT_EQ(r.trace.size(), 5000u / 7 + 2);
  TraceReplay replay(s);
  EXPECT_EQ(replay.step_of(714), 4998);
  EXPECT_EQ(replay.step_of(715), 5000);
  const std::vector<std::string_view> differ = replay_mismatches(s, r.trace);
  if (std::holds_alternative<SuperTwisting>(s.controller)) {
    // Its integral advanced at the unrecorded instants too: only s and tau can differ.
    for (const std::string_view name : differ) EXPECT_TRUE(name == "s1" || name == "s2" ||
                                                           name == "tau1" || name == "tau2")
        << name;
    EXPECT_FALSE(differ.empty()) << "the law's state should be out of reach of the record";
  } else {
    EXPECT_TRUE(differ.empty());
  }
}

INSTANTIATE_TEST_SUITE_P(Controllers, Replay, testing::kAllControllers,
                         testing::controller_name);

TEST(Replay, RecomputesARunThatDivergedAndOneAcrossTheAtan2Wrap) {
  const Scenario diverging = testing::diverging_scenario();
  const Result r = simulate(diverging);
  ASSERT_EQ(r.outcome, Outcome::kDiverged);
  ASSERT_GT(r.trace.size(), 0u);
  EXPECT_TRUE(replay_mismatches(diverging, r.trace).empty());
  Scenario across;
  across.trajectory = Circle{{-1.0, 0.2}, 0.5, 5.0, Elbow::kDown};
  EXPECT_TRUE(replay_mismatches(across, simulate(across).trace).empty());
}

TEST(Replay, PredictsTheNextStateToWithinTheIntegratorsLocalError) {
  // Heun over one held period has local error O(Ts³ |d³q/dt³|); on the paper run, with
  // |d³q| bounded by the chattering torque's effect (tau0 / M ~ 1e2..1e3 rad/s³), Ts = 1 ms
  // gives ~1e-6 rad/s, far below |dq| ~ 1 rad/s: the point is the ~20 bits it removes, so the
  // bound is loose (1e-4) and the ratio to the plain difference is what is checked.
  const Scenario s;
  const Result r = simulate(s);
  TraceReplay replay(s);
  double worst_dq = 0.0, worst_q = 0.0, worst_step = 0.0;
  for (std::size_t j = 1; j < r.trace.size(); ++j) {
    const Sample previous = r.trace.sample(j - 1);
    const Eigen::Vector2d dq = pair(r.trace, Channel::kDq1, Channel::kDq2, j);
    const Eigen::Vector2d q = pair(r.trace, Channel::kQ1, Channel::kQ2, j);
    worst_dq = std::max(worst_dq, (replay.predict_dq(previous, 1e-3) - dq).cwiseAbs().maxCoeff());
    worst_q = std::max(worst_q, (TraceReplay::predict_q(previous, dq, 1e-3) - q).cwiseAbs().maxCoeff());
    worst_step = std::max(worst_step, (pair(r.trace, Channel::kDq1, Channel::kDq2, j - 1) - dq)
                                          .cwiseAbs()
                                          .maxCoeff());
  }
  EXPECT_LT(worst_dq, 1e-4);
  EXPECT_LT(worst_q, 1e-6);
  EXPECT_LT(worst_dq, 1e-2 * worst_step);
}

}  // namespace
}  // namespace smcsim
