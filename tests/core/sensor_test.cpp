// The sensor inside the loop: quantisation onto the grid, the difference estimate and its
// low-pass recomputed from the recorded measurement, the seeded noise's statistics and its
// determinism alone, paired and in pieces, and the validation of its fields.
#include "smcsim/sensor.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <string>

#include "smcsim/errors.hpp"
#include "test_util.hpp"
#include "smcsim/simulator.hpp"

namespace smcsim {
namespace {

constexpr auto idx(Channel c) { return static_cast<std::size_t>(c); }
constexpr double kSixteenBits = 2.0 * std::numbers::pi / 65536.0;

using testing::input_error_path;

Scenario encoder(VelocityEstimate velocity) {
  Scenario s;
  s.controller = UnitVector{{10.0, 10.0}, 50.0, 0.5};
  s.sensor.resolution = {kSixteenBits, 2.0 * kSixteenBits};
  s.sensor.velocity = velocity;
  return s;
}

TEST(Sensor, QuantisationPutsEveryMeasuredAngleOnItsGrid) {
  const Result r = simulate(encoder(VelocityEstimate::kExact));
  ASSERT_EQ(r.outcome, Outcome::kSucceeded);
  ASSERT_EQ(r.trace.channel_count(), kChannelCount);
  const Eigen::Vector2d res(kSixteenBits, 2.0 * kSixteenBits);
  for (std::size_t k = 0; k < r.trace.size(); ++k) {
    const Sample x = r.trace.sample(k);
    for (int i = 0; i < 2; ++i) {
      const double q_m = x[idx(Channel::kQ1Meas) + static_cast<std::size_t>(i)];
      const double q = x[idx(Channel::kQ1) + static_cast<std::size_t>(i)];
      const double steps = q_m / res[i];
      // r round(q / r) divided by r again: an integer up to one rounding of the product.
      EXPECT_NEAR(steps, std::round(steps), 1e-9 * std::abs(steps) + 1e-12) << k;
      EXPECT_LE(std::abs(q_m - q), 0.5 * res[i] * (1.0 + 1e-9)) << "the nearest grid point";
    }
    // velocity "exact": the controller reads the true dq.
    EXPECT_EQ(x[idx(Channel::kDq1Meas)], x[idx(Channel::kDq1)]);
    EXPECT_EQ(x[idx(Channel::kDq2Meas)], x[idx(Channel::kDq2)]);
  }
}

TEST(Sensor, TheDifferenceEstimateIsTheFiniteDifferenceOfTheMeasuredAngles) {
  const Scenario s = encoder(VelocityEstimate::kDifference);
  const Result r = simulate(s);
  ASSERT_EQ(r.outcome, Outcome::kSucceeded);
  const double ts = s.simulation.control_period;
  const Sample first = r.trace.sample(0);
  EXPECT_EQ(first[idx(Channel::kDq1Meas)], first[idx(Channel::kDq1)]) << "dq_m,0 = dq(0)";
  EXPECT_EQ(first[idx(Channel::kDq2Meas)], first[idx(Channel::kDq2)]);
  for (std::size_t k = 1; k < r.trace.size(); ++k) {
    const Sample x = r.trace.sample(k);
    const Sample p = r.trace.sample(k - 1);
    for (std::size_t i = 0; i < 2; ++i) {
      EXPECT_EQ(x[idx(Channel::kDq1Meas) + i],
                (x[idx(Channel::kQ1Meas) + i] - p[idx(Channel::kQ1Meas) + i]) / ts)
          << k;
    }
  }
}

TEST(Sensor, TheLowPassFollowsItsRecursionOnTheDifferenceEstimate) {
  Scenario s = encoder(VelocityEstimate::kDifference);
  s.sensor.velocity_cutoff = 50.0;
  const Result r = simulate(s);
  ASSERT_EQ(r.outcome, Outcome::kSucceeded);
  const double ts = s.simulation.control_period;
  const double alpha = 1.0 - std::exp(-2.0 * std::numbers::pi * 50.0 * ts);
  for (std::size_t k = 1; k < r.trace.size(); ++k) {
    const Sample x = r.trace.sample(k);
    const Sample p = r.trace.sample(k - 1);
    for (std::size_t i = 0; i < 2; ++i) {
      const double v = (x[idx(Channel::kQ1Meas) + i] - p[idx(Channel::kQ1Meas) + i]) / ts;
      const double previous = p[idx(Channel::kDq1Meas) + i];
      const double expected = previous + alpha * (v - previous);
      // The same three operations; the tolerance is a few roundings of terms up to |v|.
      EXPECT_NEAR(x[idx(Channel::kDq1Meas) + i], expected, 1e-12 * (1.0 + std::abs(v))) << k;
    }
  }
}

TEST(Sensor, NoiseHasTheStandardDeviationItWasGivenAndNoBias) {
  Scenario s = encoder(VelocityEstimate::kExact);
  s.simulation.duration = 20.0;  // 20,001 samples: the estimate of σ is within 0.5 % (1/√2n)
  s.sensor.noise.q = {2e-4, 1e-4};
  s.sensor.noise.seed = 42;
  const Result r = simulate(s);
  ASSERT_EQ(r.outcome, Outcome::kSucceeded);
  for (std::size_t i = 0; i < 2; ++i) {
    const double sigma = s.sensor.noise.q[static_cast<Eigen::Index>(i)];
    const double res = s.sensor.resolution[static_cast<Eigen::Index>(i)];
    double sum = 0.0, sum_sq = 0.0;
    const std::size_t n = r.trace.size();
    for (std::size_t k = 0; k < n; ++k) {
      const Sample x = r.trace.sample(k);
      const double e = x[idx(Channel::kQ1Meas) + i] - quantize(x[idx(Channel::kQ1) + i], res);
      sum += e;
      sum_sq += e * e;
    }
    const double mean = sum / static_cast<double>(n);
    const double sd = std::sqrt((sum_sq - sum * mean) / static_cast<double>(n - 1));
    EXPECT_NEAR(sd, sigma, 0.05 * sigma) << "joint " << i + 1;
    EXPECT_LT(std::abs(mean), 4.0 * sigma / std::sqrt(static_cast<double>(n))) << "joint " << i + 1;
  }
}

TEST(Sensor, TheSameSeedGivesTheSameBitsAloneInAPairAndInPieces) {
  Scenario s;
  s.sensor.noise.q = {1e-4, 1e-4};
  s.sensor.noise.dq = {1e-2, 1e-2};
  s.sensor.noise.seed = 7;
  const Result alone = simulate(s);
  ASSERT_EQ(alone.outcome, Outcome::kSucceeded);
  EXPECT_EQ(simulate(s).trace, alone.trace);
  // Paired with a run of another seed (a sensor does not change the loop's shape).
  Scenario other = s;
  other.sensor.noise.seed = 8;
  ASSERT_TRUE(loop_shape(s).pairs_with(loop_shape(other)));
  const std::array<Result, 2> pair = simulate_pair(other, s);
  EXPECT_EQ(pair[1].trace, alone.trace);
  EXPECT_FALSE(pair[0].trace == alone.trace) << "another seed, other noise";
  // In pieces of 97 samples, as a re-simulation streams it.
  Simulation run(s);
  Trace pieces(static_cast<std::size_t>(s.sample_count()), s.channel_count());
  while (run.advance(pieces, 97)) {
  }
  EXPECT_EQ(pieces, alone.trace);
}

TEST(Sensor, StandardNormalNumbersAreAPureFunctionOfSeedInstantAndChannel) {
  EXPECT_EQ(standard_normal(1, 5, 0), standard_normal(1, 5, 0));
  EXPECT_NE(standard_normal(1, 5, 0), standard_normal(2, 5, 0));
  EXPECT_NE(standard_normal(1, 5, 0), standard_normal(1, 6, 0));
  EXPECT_NE(standard_normal(1, 5, 0), standard_normal(1, 5, 1));
  // Moments over 200,000 draws: the sample mean within 4 standard errors of 0, the variance
  // within 4 of 1 (the variance of s² is 2/n for a normal), the kurtosis near 3.
  const int n = 200000;
  double m1 = 0.0, m2 = 0.0, m4 = 0.0;
  for (int k = 0; k < n; ++k) {
    const double x = standard_normal(123, k, static_cast<unsigned>(k % 4));
    m1 += x;
    m2 += x * x;
    m4 += x * x * x * x;
  }
  m1 /= n;
  m2 /= n;
  m4 /= n;
  EXPECT_LT(std::abs(m1), 4.0 / std::sqrt(n));
  EXPECT_LT(std::abs(m2 - 1.0), 4.0 * std::sqrt(2.0 / n));
  EXPECT_NEAR(m4, 3.0, 0.1);
}

TEST(Sensor, ValidationNamesTheField) {
  Scenario s;
  s.sensor.resolution = {0.0, -1e-3};
  EXPECT_EQ(input_error_path(s), "/sensor/resolution/1");
  s = Scenario{};
  s.sensor.velocity_cutoff = 500.0;  // the Nyquist frequency at Ts = 1 ms
  EXPECT_EQ(input_error_path(s), "/sensor/velocity_cutoff");
  s.sensor.velocity_cutoff = 499.0;
  EXPECT_EQ(input_error_path(s), "");
  s.sensor.velocity_cutoff = 0.0;
  EXPECT_EQ(input_error_path(s), "/sensor/velocity_cutoff");
  s = Scenario{};
  s.sensor.noise.q = {1e-4, 0.0};
  EXPECT_EQ(input_error_path(s), "/sensor/noise/seed") << "noise without a seed";
  s.sensor.noise.seed = kMaxNoiseSeed + 1;
  EXPECT_EQ(input_error_path(s), "/sensor/noise/seed");
  s.sensor.noise.seed = 1;
  EXPECT_EQ(input_error_path(s), "");
  s.sensor.noise.dq = {0.0, 1e-3};
  s.sensor.velocity = VelocityEstimate::kDifference;
  EXPECT_EQ(input_error_path(s), "/sensor/noise/dq") << "velocity noise that would not be used";
  s.sensor.noise.dq = {0.0, -1.0};
  EXPECT_EQ(input_error_path(s), "/sensor/noise/dq/1");
}

}  // namespace
}  // namespace smcsim
