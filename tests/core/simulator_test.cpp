#include "smcsim/simulator.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <vector>

#include "smcsim/desired_path.hpp"
#include "smcsim/errors.hpp"
#include "test_util.hpp"
#include "smcsim/integrator.hpp"

namespace smcsim {
namespace {

Scenario paper(double tau0 = 50.0, double boundary_layer = 0.0) {
  Scenario s;  // defaults: Table 1 arm, Table 3 circle, c = (10, 10), Ts = 1 ms, 5 s
  s.controller = UnitVector{{10.0, 10.0}, tau0, boundary_layer};
  return s;
}

// A stiff computed-torque loop sampled far too slowly: the discrete loop is unstable.
Scenario diverging() {
  Scenario s = paper();
  s.controller = ComputedTorque{{1e6, 1e6}, {1e4, 1e4}};
  s.simulation.control_period = 0.01;
  return s;
}

using testing::input_error_path;

TEST(Simulator, PaperScenarioRecordsEveryPeriodFromZeroToDurationInclusive) {
  const Result r = simulate(paper());
  ASSERT_EQ(r.outcome, Outcome::kSucceeded) << r.message;
  ASSERT_EQ(r.trace.size(), 5001u);
  EXPECT_EQ(r.trace[Channel::kT].front(), 0.0);
  EXPECT_DOUBLE_EQ(r.trace[Channel::kT].back(), 5.0);
  EXPECT_DOUBLE_EQ(r.trace[Channel::kT][1234], 1.234);
}

TEST(Simulator, PaperScenarioTracksWithTau0Of50) {
  // The sign law is not bit-stable across compilers: assert the invariant, with margin (the
  // value measured here is about 1.2 mm).
  const Result r = simulate(paper(50.0));
  EXPECT_LT(r.metrics.rms_ee_error, 5e-3);
  EXPECT_LT(r.metrics.max_ee_error, 1e-2);
  // On the manifold from the start and kept there: reached at t = 0, all the run on it
  // (||s|| peaks at a few 0.01 rad/s, measured).
  ASSERT_TRUE(r.metrics.reaching_time.has_value());
  EXPECT_EQ(*r.metrics.reaching_time, 0.0);
  EXPECT_EQ(r.metrics.on_manifold_fraction, 1.0);
}

double sliding_norm(const Result& r, std::size_t k) {
  return std::hypot(r.trace[Channel::kS1][k], r.trace[Channel::kS2][k]);
}

// The reaching metrics against their definitions over the recorded ||s_k||: every sample from
// reaching_time on is within the threshold and the one before it is not; no sample before
// first_reach_time is within it; on_manifold_fraction counts at least the samples from
// reaching_time on and at most those from first_reach_time on.
void expect_reaching_metrics_as_defined(const Result& r, double threshold) {
  const Metrics& m = r.metrics;
  const auto t = r.trace[Channel::kT];
  const std::size_t n = r.trace.size();
  std::size_t settled = n;  // first index of the final run within the threshold
  if (m.reaching_time) {
    settled = static_cast<std::size_t>(std::find(t.begin(), t.end(), *m.reaching_time) - t.begin());
    ASSERT_LT(settled, n) << "reaching_time " << *m.reaching_time << " is no sample time";
    for (std::size_t k = settled; k < n; ++k) ASSERT_LE(sliding_norm(r, k), threshold) << k;
    if (settled > 0) {
      EXPECT_GT(sliding_norm(r, settled - 1), threshold);
    }
  } else {
    EXPECT_GT(sliding_norm(r, n - 1), threshold);
  }
  std::size_t first = n;
  if (m.first_reach_time) {
    if (m.reaching_time) {
      ASSERT_LE(*m.first_reach_time, *m.reaching_time);
    }
    first =
        static_cast<std::size_t>(std::find(t.begin(), t.end(), *m.first_reach_time) - t.begin());
    ASSERT_LT(first, n);
    EXPECT_LE(sliding_norm(r, first), threshold);
  } else {
    EXPECT_FALSE(m.reaching_time.has_value());
  }
  for (std::size_t k = 0; k < first; ++k) ASSERT_GT(sliding_norm(r, k), threshold) << k;
  const double count = static_cast<double>(n);
  EXPECT_GE(m.on_manifold_fraction, static_cast<double>(n - settled) / count);
  EXPECT_LE(m.on_manifold_fraction, static_cast<double>(n - first) / count);
}

TEST(Simulator, PaperScenarioFailsToTrackWithTau0Of20) {
  // Measured about 0.65 m: the torque cannot follow the desired acceleration.
  const Result r = simulate(paper(20.0));
  EXPECT_GT(r.metrics.rms_ee_error, 0.1);
  // It starts on the manifold (s = 0 at the desired state) and loses it: ||s|| grows to about
  // 8 rad/s (measured). Reached at t = 0, it never settles: no reaching time.
  ASSERT_TRUE(r.metrics.first_reach_time.has_value());
  EXPECT_EQ(*r.metrics.first_reach_time, 0.0);
  EXPECT_FALSE(r.metrics.reaching_time.has_value());
  double peak = 0.0;
  for (std::size_t k = 0; k < r.trace.size(); ++k) peak = std::max(peak, sliding_norm(r, k));
  EXPECT_GT(peak, 1.0);
  EXPECT_LT(r.metrics.on_manifold_fraction, 0.5);  // 0.37 measured
  expect_reaching_metrics_as_defined(r, 0.1);
}

TEST(Simulator, ARunThatNeverReachesTheManifoldHasNoReachingTimes) {
  // From q = (0, 1) rad at rest, against q_d(0) = (0.140, 0.896) rad: ||s(0)|| = ||C q_e(0)||
  // = 1.75 rad/s, more than tau0 = 50 can bring under 0.1 within 0.1 s (the same start
  // reaches it later in the 5 s run of StartsOnTheDesiredStateByDefault...).
  Scenario s = paper(50.0);
  s.simulation.duration = 0.1;
  s.simulation.q0 = Eigen::Vector2d(0.0, 1.0);
  const Result r = simulate(s);
  ASSERT_EQ(r.outcome, Outcome::kSucceeded);
  EXPECT_FALSE(r.metrics.reaching_time.has_value());
  EXPECT_FALSE(r.metrics.first_reach_time.has_value());
  EXPECT_EQ(r.metrics.on_manifold_fraction, 0.0);
  expect_reaching_metrics_as_defined(r, 0.1);
}

TEST(Simulator, IdealUnitLawAppliesExactlyTau0WhereverSIsNonZero) {
  const Result r = simulate(paper(50.0));
  const auto s1 = r.trace[Channel::kS1], s2 = r.trace[Channel::kS2];
  const auto t1 = r.trace[Channel::kTau1], t2 = r.trace[Channel::kTau2];
  int checked = 0;
  for (std::size_t k = 0; k < r.trace.size(); ++k) {
    if (s1[k] == 0.0 && s2[k] == 0.0) continue;
    EXPECT_NEAR(std::hypot(t1[k], t2[k]), 50.0, 1e-12);
    ++checked;
  }
  EXPECT_GT(checked, 4900);
}

TEST(Simulator, BoundaryLayerCutsChatteringByOverHundredfold) {
  // Measured ratio about 2400 with φ = 0.1 rad/s, for an rms error still under 5 mm.
  const Result ideal = simulate(paper(50.0, 0.0));
  const Result smooth = simulate(paper(50.0, 0.1));
  EXPECT_GT(ideal.metrics.torque_variation, 100.0 * smooth.metrics.torque_variation);
  EXPECT_LT(smooth.metrics.rms_ee_error, 5e-3);
}

TEST(Simulator, IdealLawChattersAboveTheCutoffWhereABoundaryLayerDoesNot) {
  // An invariant, not a bit pattern: the ideal law switches every period (power near the
  // Nyquist frequency, 500 Hz); with φ = 0.1 the torque is smooth and what lies above 10 Hz is
  // the rectangular record's leakage.
  const Result ideal = simulate(paper(50.0, 0.0));
  const Result smooth = simulate(paper(50.0, 0.1));
  EXPECT_GT(ideal.metrics.chattering_power, 0.5);
  EXPECT_GT(ideal.metrics.chattering_power, 50.0 * smooth.metrics.chattering_power);
  ASSERT_TRUE(ideal.metrics.chattering_frequency.has_value());
  EXPECT_GT(*ideal.metrics.chattering_frequency, 100.0);
  EXPECT_GT(ideal.metrics.rms_torque_rate, 100.0 * smooth.metrics.rms_torque_rate);
  EXPECT_GT(ideal.metrics.switching_rate, 10.0 * smooth.metrics.switching_rate);
}

TEST(Simulator, SampleHoldsTheStateAtTkAndTheTorqueAppliedFromTk) {
  // Recompute the controller from the recorded state at t_k: it must give the recorded torque.
  Scenario s = paper(50.0, 0.1);
  const Result r = simulate(s);
  ControllerState state;
  for (std::size_t k : {0u, 1u, 700u, 2500u, 5000u}) {
    const double t = r.trace[Channel::kT][k];
    const Eigen::Vector2d q(r.trace[Channel::kQ1][k], r.trace[Channel::kQ2][k]);
    const Eigen::Vector2d dq(r.trace[Channel::kDq1][k], r.trace[Channel::kDq2][k]);
    // The simulator starts from the notes' q_d(0), then follows q_d1 from sample to sample
    // (desired_state with a reference).
    const DesiredState d = k == 0 ? desired_state(s.robot, s.trajectory, t)
                                  : desired_state(s.robot, s.trajectory, t, r.trace[Channel::kQd1][k]);
    const ControlOutput u = control(s.controller, s.robot, state, q, dq, d, 1e-3);
    EXPECT_DOUBLE_EQ(u.tau[0], r.trace[Channel::kTau1][k]) << "k = " << k;
    EXPECT_DOUBLE_EQ(u.tau[1], r.trace[Channel::kTau2][k]) << "k = " << k;
  }
}

TEST(Simulator, StartsOnTheDesiredStateByDefaultAndFromTheGivenOneOtherwise) {
  Scenario s = paper();
  const Result r = simulate(s);
  EXPECT_EQ(r.trace[Channel::kQ1][0], r.trace[Channel::kQd1][0]);
  EXPECT_EQ(r.trace[Channel::kDq2][0], 0.0);
  s.simulation.q0 = Eigen::Vector2d(0.0, 1.0);
  s.simulation.dq0 = Eigen::Vector2d(0.5, 0.0);
  const Result offset = simulate(s);
  EXPECT_EQ(offset.trace[Channel::kQ1][0], 0.0);
  EXPECT_EQ(offset.trace[Channel::kDq1][0], 0.5);
  // Off the manifold at t = 0, it reaches ||s|| <= 0.1 later in the run and stays there.
  ASSERT_TRUE(offset.metrics.reaching_time.has_value());
  EXPECT_GT(*offset.metrics.reaching_time, 0.0);
  EXPECT_GT(*offset.metrics.first_reach_time, 0.0);
  EXPECT_GT(offset.metrics.on_manifold_fraction, 0.0);
  EXPECT_LT(offset.metrics.on_manifold_fraction, 1.0);
  expect_reaching_metrics_as_defined(offset, 0.1);
}

TEST(Simulator, IsDeterministic) {
  const Result a = simulate(paper());
  const Result b = simulate(paper());
  EXPECT_TRUE(a.trace == b.trace);  // bit for bit
}

// Every sample of `run` advanced `block` samples at a time.
std::vector<Sample> in_blocks(const Scenario& s, std::int64_t block) {
  Simulation run(s);
  std::vector<Sample> all;
  std::vector<Sample> piece;
  bool more = true;
  while (more) {
    piece.clear();
    more = run.advance(piece, block);
    EXPECT_LE(static_cast<std::int64_t>(piece.size()), block);
    if (more) {
      EXPECT_EQ(static_cast<std::int64_t>(piece.size()), block);
    }
    all.insert(all.end(), piece.begin(), piece.end());
  }
  EXPECT_TRUE(run.ended());
  piece.clear();
  EXPECT_FALSE(run.advance(piece, block));  // an ended run gives nothing more
  EXPECT_TRUE(piece.empty());
  return all;
}

// The same code continued, not a second implementation: equal bit for bit within one build,
// for the discontinuous law too, and for super-twisting, whose integral state crosses pauses.
TEST(Simulator, ARunAdvancedInBlocksGivesTheSamplesOfOneRun) {
  std::vector<Scenario> scenarios{paper(), paper(50.0, 0.1)};
  scenarios[1].simulation.record_every = 3;
  scenarios.push_back(paper());
  scenarios.back().controller = SuperTwisting{};
  for (const Scenario& s : scenarios) {
    const Result whole = simulate(s);
    for (const std::int64_t block : {std::int64_t{1}, std::int64_t{7}, std::int64_t{8192}}) {
      const std::vector<Sample> pieces = in_blocks(s, block);
      ASSERT_EQ(pieces.size(), whole.trace.size()) << block;
      for (std::size_t j = 0; j < pieces.size(); ++j) {
        const Sample expected = whole.trace.sample(j);
        ASSERT_EQ(std::memcmp(pieces[j].data(), expected.data(), sizeof(Sample)), 0)
            << "sample " << j << ", blocks of " << block;
      }
    }
  }
}

TEST(Simulator, ARunAdvancedInBlocksDivergesWhereTheWholeRunDoes) {
  const Scenario s = diverging();
  const Result whole = simulate(s);
  ASSERT_EQ(whole.outcome, Outcome::kDiverged);
  Simulation run(s);
  std::vector<Sample> all;
  while (run.advance(all, 3)) {
  }
  EXPECT_EQ(run.outcome(), Outcome::kDiverged);
  EXPECT_EQ(run.message(), whole.message);
  EXPECT_EQ(all.size(), whole.trace.size());
}

TEST(Simulator, ARunAdvancedInBlocksIsCanceledByItsHook) {
  Scenario s = paper();
  s.simulation.duration = 50.0;
  Simulation run(s);
  std::vector<Sample> block;
  EXPECT_TRUE(run.advance(block, 100, [](double) { return true; }));
  EXPECT_EQ(block.size(), 100u);
  // The hook is polled every kHookEveryRk4Steps / substeps periods: refused at the first poll.
  EXPECT_FALSE(run.advance(block, 1000000, [](double) { return false; }));
  EXPECT_EQ(run.outcome(), Outcome::kCanceled);
  EXPECT_LE(block.size(), 100u + static_cast<std::size_t>(kHookEveryRk4Steps / 4) + 1);
}

// What a run advanced alone gives, against one advanced in a lane beside another: the same
// samples bit for bit (Trace's == compares bit patterns), the same outcome, message and
// metrics. Within one build only, which is the guarantee a sweep needs: its point's trace is
// re-simulated alone and must match the metrics it stored from a pair.
void expect_same_run(const Result& alone, const Result& paired, const std::string& what) {
  EXPECT_TRUE(alone.trace == paired.trace) << what;
  EXPECT_EQ(alone.trace.size(), paired.trace.size()) << what;
  EXPECT_EQ(alone.outcome, paired.outcome) << what;
  EXPECT_EQ(alone.message, paired.message) << what;
  EXPECT_EQ(std::memcmp(&alone.metrics.rms_ee_error, &paired.metrics.rms_ee_error,
                        sizeof(double)),
            0)
      << what;
  EXPECT_EQ(std::memcmp(&alone.metrics.chattering_power, &paired.metrics.chattering_power,
                        sizeof(double)),
            0)
      << what;
}

void expect_pair_matches_each_alone(const Scenario& a, const Scenario& b,
                                    const std::string& what) {
  const std::array<Result, 2> together = simulate_pair(a, b);
  expect_same_run(simulate(a), together[0], what + ", first lane");
  expect_same_run(simulate(b), together[1], what + ", second lane");
}

TEST(Simulator, TwoRunsAdvancedTogetherAreEachTheRunAloneBitForBit) {
  Scenario heavy = paper(60.0);
  heavy.payload = 1.5;
  heavy.robot.friction = {0.3, 0.1};
  expect_pair_matches_each_alone(paper(), heavy, "tau0 50 and a heavier plant with friction");
  Scenario twisting = paper();
  twisting.controller = SuperTwisting{};
  expect_pair_matches_each_alone(paper(50.0, 0.1), twisting, "boundary layer, super-twisting");
  Scenario limited = paper();
  limited.controller = Componentwise{};
  limited.torque_limit = Eigen::Vector2d(30.0, 8.0);
  Scenario computed = paper();
  computed.controller = ComputedTorque{};
  computed.simulation.q0 = Eigen::Vector2d(0.3, -0.2);
  expect_pair_matches_each_alone(limited, computed, "componentwise limited, computed torque");
  Scenario thinned = paper(80.0);
  thinned.simulation.record_every = 3;
  Scenario thinned_too = paper(20.0);
  thinned_too.simulation.record_every = 3;
  expect_pair_matches_each_alone(thinned, thinned_too, "record_every 3");
  expect_pair_matches_each_alone(paper(), paper(), "one scenario twice");
}

TEST(Simulator, TwoRunsOnOneSharedDesiredPathAreEachTheRunAlone) {
  const Scenario a = paper(50.0);
  Scenario b = paper(120.0, 0.05);
  b.payload = 2.0;  // the plant only: the path is the nominal robot's
  const DesiredPath path = precompute_desired_path(a);
  const std::array<Result, 2> together = simulate_pair(a, b, {}, {}, &path, &path);
  expect_same_run(simulate(a), together[0], "a");
  expect_same_run(simulate(b), together[1], "b");
}

TEST(Simulator, WhenOneOfTwoRunsDivergesTheOtherGoesOnAlone) {
  Scenario slow = paper();
  slow.simulation.control_period = 0.01;  // diverging()'s grid, so the two share a loop
  expect_pair_matches_each_alone(diverging(), slow, "diverging first");
  expect_pair_matches_each_alone(slow, diverging(), "diverging second");
  EXPECT_EQ(simulate_pair(slow, diverging())[1].outcome, Outcome::kDiverged);
  EXPECT_EQ(simulate_pair(slow, diverging())[0].outcome, Outcome::kSucceeded);
}

TEST(Simulator, WhenOneOfTwoRunsIsCanceledTheOtherGoesOnAlone) {
  const auto stop_at_third_poll = [](int& calls) {
    return [&calls](double) { return ++calls < 3; };
  };
  int alone_calls = 0;
  const Result canceled_alone = simulate(paper(), stop_at_third_poll(alone_calls));
  ASSERT_EQ(canceled_alone.outcome, Outcome::kCanceled);
  for (const bool first : {true, false}) {
    int calls = 0;
    int other_calls = 0;
    double other_last = 0.0;
    const ProgressHook cancel = stop_at_third_poll(calls);
    const ProgressHook watch = [&](double done) {
      ++other_calls;
      other_last = done;
      return true;
    };
    const Scenario other = paper(70.0);
    const std::array<Result, 2> r = first ? simulate_pair(paper(), other, cancel, watch)
                                          : simulate_pair(other, paper(), watch, cancel);
    expect_same_run(canceled_alone, r[first ? 0 : 1], "canceled lane");
    expect_same_run(simulate(other), r[first ? 1 : 0], "the lane that went on");
    EXPECT_EQ(calls, alone_calls);
    EXPECT_EQ(other_last, 1.0);  // its hook heard of its end, once
    EXPECT_GT(other_calls, 3);
  }
}

TEST(Simulator, TwoRunsOfOtherLengthsShareTheLoopUntilTheShorterEnds) {
  Scenario longer = paper(70.0);
  longer.simulation.duration = 6.0;
  expect_pair_matches_each_alone(paper(), longer, "another duration");
  Scenario coarse = paper();
  coarse.simulation.record_every = 2;
  expect_pair_matches_each_alone(coarse, paper(), "another record_every");

  // advance_together() stops when the first ends, the other paused where advance() goes on.
  const Scenario shorter = paper();
  Simulation a(shorter);
  Simulation b(longer);
  ASSERT_TRUE(can_advance_together(a, b));
  Trace trace_a(5001);
  Trace trace_b(6001);
  advance_together(a, trace_a, {}, b, trace_b, {});
  EXPECT_TRUE(a.ended());
  EXPECT_FALSE(b.ended());
  EXPECT_EQ(trace_a.size(), 5001U);
  EXPECT_EQ(trace_b.size(), 5001U);  // t = 0 .. 5 s, as far as the shorter run went
  EXPECT_FALSE(can_advance_together(a, b));
  EXPECT_FALSE(b.advance(trace_b, 100000));
  expect_same_run(simulate(longer), result_of(b, std::move(trace_b)), "the longer one, resumed");
  expect_same_run(simulate(paper()), result_of(a, std::move(trace_a)), "the shorter one");
}

TEST(Simulator, RunsThatCannotShareALoopRunOneAfterTheOther) {
  Scenario finer = paper();
  finer.simulation.substeps = 8;
  Scenario disturbed = paper();
  disturbed.disturbance.amplitude = {5.0, 2.0};
  disturbed.disturbance.frequency = 3.0;
  Scenario slower = paper();
  slower.simulation.control_period = 2e-3;
  const Scenario base = paper();
  for (const Scenario* other : {&finer, &disturbed, &slower}) {
    const Simulation a(base);
    const Simulation b(*other);
    EXPECT_FALSE(can_advance_together(a, b));
    EXPECT_FALSE(can_advance_together(b, a));
  }
  expect_pair_matches_each_alone(paper(), finer, "other substeps");
  expect_pair_matches_each_alone(disturbed, paper(), "a disturbance");
  expect_pair_matches_each_alone(slower, paper(), "another control period");
}

TEST(Simulator, RecordEveryThinsTheTraceAndKeepsTheLastInstant) {
  Scenario s = paper();
  s.simulation.record_every = 3;  // 5000 = 3 × 1666 + 2: samples 0, 3, ..., 4998, then 5000
  EXPECT_EQ(s.sample_count(), 1668);
  const Result r = simulate(s);
  ASSERT_EQ(r.trace.size(), 1668u);
  EXPECT_DOUBLE_EQ(r.trace[Channel::kT][1], 0.003);
  EXPECT_DOUBLE_EQ(r.trace[Channel::kT].back(), 5.0);
}

TEST(Simulator, ComponentwiseSuperTwistingAndComputedTorqueTrackThePaperCircle) {
  // Default gains of each law; each measured well under the bound (1.1 mm, 1.1 mm, 0.03 mm).
  for (const Controller& law :
       {Controller{Componentwise{}}, Controller{SuperTwisting{}}, Controller{ComputedTorque{}}}) {
    Scenario s;
    s.controller = law;
    const Result r = simulate(s);
    EXPECT_EQ(r.outcome, Outcome::kSucceeded);
    EXPECT_LT(r.metrics.rms_ee_error, 5e-3) << "law index " << law.index();
  }
}

TEST(Simulator, SlidingModeRejectsAPayloadThatBreaksComputedTorque) {
  // 2 kg at the tip of the plant only: the model mismatch sliding mode exists for.
  Scenario smc = paper(50.0);
  smc.payload = 2.0;
  Scenario ctc = smc;
  ctc.controller = ComputedTorque{};
  const double smc_error = simulate(smc).metrics.rms_ee_error;
  const double ctc_error = simulate(ctc).metrics.rms_ee_error;
  EXPECT_LT(smc_error, 5e-3);
  EXPECT_GT(ctc_error, 2.0 * smc_error);
}

TEST(Simulator, TorqueLimitBoundsEveryRecordedTorque) {
  Scenario s = paper(50.0);
  s.torque_limit = Eigen::Vector2d(30.0, 10.0);
  const Result r = simulate(s);
  for (std::size_t k = 0; k < r.trace.size(); ++k) {
    EXPECT_LE(std::abs(r.trace[Channel::kTau1][k]), 30.0);
    EXPECT_LE(std::abs(r.trace[Channel::kTau2][k]), 10.0);
  }
}

TEST(Simulator, ConstantDisturbanceIsRejectedBySlidingMode) {
  Scenario s = paper(50.0);
  s.disturbance.constant = Eigen::Vector2d(5.0, -2.0);
  s.disturbance.amplitude = Eigen::Vector2d(3.0, 1.0);
  s.disturbance.frequency = 2.0;
  EXPECT_LT(simulate(s).metrics.rms_ee_error, 5e-3);
}

TEST(Simulator, DisturbanceTorqueFollowsItsFormula) {
  const Disturbance d{{1.0, -1.0}, {2.0, 0.5}, 0.25};
  EXPECT_LT((disturbance_torque(d, 1.0) - Eigen::Vector2d(3.0, -0.5)).norm(), 1e-15);
}

TEST(Simulator, HookCancelsARunningSimulation) {
  Scenario s = paper();
  s.simulation.duration = 50.0;
  int calls = 0;
  const Result r = simulate(s, [&](double done) {
    EXPECT_GE(done, 0.0);
    EXPECT_LE(done, 1.0);
    return ++calls < 3;
  });
  EXPECT_EQ(r.outcome, Outcome::kCanceled);
  EXPECT_EQ(calls, 3);
  EXPECT_LT(r.trace.size(), 50001u / 4);
}

TEST(Simulator, HookIsPolledOftenEnoughToCancelQuickly) {
  // Poll spacing in RK4 steps bounds the cancel latency whatever substeps is.
  Scenario s = paper();
  s.simulation.substeps = 100;
  double last = 0.0;
  double largest_gap = 0.0;
  simulate(s, [&](double done) {
    largest_gap = std::max(largest_gap, done - last);
    last = done;
    return true;
  });
  // 5000 periods × 100 substeps = 500 000 RK4 steps; a poll every ~4096 of them.
  EXPECT_LE(largest_gap, 4096.0 / 500000.0 + 1e-12);
  EXPECT_EQ(last, 1.0);
}

TEST(Simulator, DivergenceEndsTheRunWithAMessageAndNoNonFiniteSample) {
  const Result r = simulate(diverging());
  EXPECT_EQ(r.outcome, Outcome::kDiverged);
  EXPECT_NE(r.message.find("diverged"), std::string::npos);
  for (std::size_t c = 0; c < kIdealChannelCount; ++c) {
    for (const double v : r.trace.column(c)) ASSERT_TRUE(std::isfinite(v)) << kChannelNames[c];
  }
}

TEST(Simulator, ValidationNamesTheOffendingField) {
  Scenario s = paper();
  s.simulation.duration = 5.0005;
  EXPECT_EQ(input_error_path(s), "/simulation/duration");  // not a multiple of Ts
  s = paper();
  s.simulation.duration = 1e4;
  s.simulation.control_period = 1e-3;  // 1e7 steps
  EXPECT_EQ(input_error_path(s), "/simulation/duration");
  s = paper();
  s.simulation.duration = 1500.0;  // 1.5e6 steps, 1.5e6 samples
  EXPECT_EQ(input_error_path(s), "/simulation/record_every");
  s = paper();
  s.payload = -1.0;
  EXPECT_EQ(input_error_path(s), "/plant/payload");
  s = paper();
  s.torque_limit = Eigen::Vector2d(1.0, 0.0);
  EXPECT_EQ(input_error_path(s), "/torque_limit/1");
  s = paper();
  s.simulation.q0 = Eigen::Vector2d(NAN, 0.0);
  EXPECT_EQ(input_error_path(s), "/simulation/initial_state/q/0");
  s = paper();
  s.trajectory = Circle{{1.0, 1.0}, 0.9, 5.0, Elbow::kDown};
  EXPECT_EQ(input_error_path(s), "/trajectory");
  s = paper();
  s.simulation.substeps = 0;
  EXPECT_EQ(input_error_path(s), "/simulation/substeps");
  for (const double cutoff : {0.0, -1.0, double{NAN}, double{INFINITY}}) {
    Scenario c = paper();
    c.simulation.chattering_cutoff = cutoff;
    EXPECT_EQ(input_error_path(c), "/simulation/chattering_cutoff") << cutoff;
  }
  EXPECT_EQ(input_error_path(paper()), "");
  EXPECT_THROW(simulate(s), InputError);
}

TEST(Simulator, ChatteringCutoffAtOrAboveTheRecordsNyquistFrequencyMeasuresNothing) {
  // Ts = 1 ms recorded every 10 periods: samples 10 ms apart, Nyquist 50 Hz. Valid (the
  // default 10 Hz must not turn coarse recordings into errors), but nothing lies above it.
  Scenario s = paper();
  s.simulation.duration = 1.0;
  s.simulation.record_every = 10;
  s.simulation.chattering_cutoff = 49.0;
  const Result below = simulate(s);
  EXPECT_GT(below.metrics.chattering_power, 0.0);
  EXPECT_TRUE(below.metrics.chattering_frequency.has_value());
  s.simulation.chattering_cutoff = 50.0;
  const Result at = simulate(s);
  EXPECT_EQ(at.metrics.chattering_power, 0.0);
  EXPECT_FALSE(at.metrics.chattering_frequency.has_value());
}

}  // namespace
}  // namespace smcsim

namespace smcsim {
namespace {

TEST(Simulator, MatchesAStraightforwardReferenceLoopForASmoothLaw) {
  // An independent re-implementation: ZOH, RK4 on (q, dq) with std::sin/cos in every stage
  // (the simulator carries cos q2 and sin q2 in its state instead), q_d from desired_state.
  // Computed torque is smooth, so the two agree to round-off growth only.
  Scenario s;
  s.controller = ComputedTorque{};
  s.simulation.q0 = Eigen::Vector2d(0.3, 0.7);  // start off the path: a real transient
  const Result r = simulate(s);
  ASSERT_EQ(r.outcome, Outcome::kSucceeded);
  const ArmModel& m = s.robot;
  Eigen::Matrix<double, 4, 1> x;
  x << *s.simulation.q0, desired_state(m, s.trajectory, 0.0).dq;
  ControllerState cs;
  const double ts = s.simulation.control_period, h = ts / s.simulation.substeps;
  double worst = 0.0;
  for (std::int64_t k = 0; k <= s.control_steps(); ++k) {
    const double t = static_cast<double>(k) * ts;
    const auto kk = static_cast<std::size_t>(k);
    worst = std::max({worst, std::abs(x[0] - r.trace[Channel::kQ1][kk]),
                      std::abs(x[1] - r.trace[Channel::kQ2][kk])});
    const DesiredState d = desired_state(m, s.trajectory, t);
    const Eigen::Vector2d tau = control(s.controller, m, cs, x.head<2>(), x.tail<2>(), d, ts).tau;
    const auto f = [&](double, const Eigen::Matrix<double, 4, 1>& y) {
      Eigen::Matrix<double, 4, 1> dy;
      dy << y.tail<2>(),
          forward_dynamics(m, Eigen::Vector2d(y.head<2>()), Eigen::Vector2d(y.tail<2>()), tau);
      return dy;
    };
    for (int i = 0; i < s.simulation.substeps; ++i) x = rk4_step(f, t + i * h, x, h);
  }
  EXPECT_LT(worst, 1e-10);  // measured 2.2e-16; both are exact to round-off
}

TEST(Simulator, FollowsAPathAcrossTheNegativeXAxisWithoutAJumpInQd1) {
  // atan2 wraps at ±π where the tip crosses the negative x axis; q_d1 must not jump by 2π.
  Scenario s;
  s.trajectory = Circle{{-1.0, 0.2}, 0.5, 5.0, Elbow::kDown};
  const Result r = simulate(s);
  ASSERT_EQ(r.outcome, Outcome::kSucceeded) << r.message;
  const auto& qd1 = r.trace[Channel::kQd1];
  double largest_step = 0.0;
  for (std::size_t k = 1; k < qd1.size(); ++k) {
    largest_step = std::max(largest_step, std::abs(qd1[k] - qd1[k - 1]));
  }
  EXPECT_LT(largest_step, 0.01);  // ~1 rad/s x 1 ms at most along this path
  EXPECT_LT(r.metrics.rms_ee_error, 5e-3);
}

}  // namespace
}  // namespace smcsim
